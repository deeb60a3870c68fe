"""Suite-wide hooks."""

#: the longest test files (training runs, videos) are collected first, each keeping its own order:
#: ``make test`` runs the files in two pytest-xdist workers (``--dist loadfile``) in collection
#: order, and a long file that started last would leave one worker running alone at the end
LONGEST_FIRST = ("test_train_evaluate.py", "test_zoo.py", "test_render.py", "test_envs.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))  # stable sort


def pytest_configure(config):
    # every test session (and each pytest-xdist worker) caches behaviour cloning's demonstrations
    # (agents.pretrain.cache_dir) in a fresh folder of its own, never in the user's cache
    import os
    import tempfile

    os.environ["CRANE_ENV_CACHE"] = config._crane_env_cache = tempfile.mkdtemp(prefix="crane_env_cache-")


def pytest_unconfigure(config):
    import shutil

    folder = getattr(config, "_crane_env_cache", None)
    if folder:
        shutil.rmtree(folder, ignore_errors=True)
