"""Controllers and the library behind ``train.py`` and ``evaluate.py``, one job a module:

    baselines   baseline controllers (one name each: BASELINES) and the actuator-limited lower bound
    planning    their rate plans
    pretrain    behaviour cloning (DAgger) of a baseline into an SB3 policy
    io          atomic writes, the output-folder guard, the one user-error type (crane_env._io)
    runs        run config, Zoo-format hyperparameters, the run-folder protocol
    callbacks   SB3 callbacks of a run (checkpoints, periodic evaluation, behaviour cloning and value
                warm-up as BehaviourCloning, the callback a Zoo config names)
    policies    policy resolution: baseline names, train.py and rl_zoo3 run folders, DIR@WHICH
    evaluate    the one evaluation loop, record type and metrics (also ``python -m agents.evaluate``)
    report      evaluate.py's figures, Markdown and evaluation.json
"""
