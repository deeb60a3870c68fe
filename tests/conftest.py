"""Suite-wide hooks."""

#: the longest test files (training runs, videos) are collected first, each keeping its own order:
#: ``make test`` runs the files in two pytest-xdist workers (``--dist loadfile``) in collection
#: order, and a long file that started last would leave one worker running alone at the end
LONGEST_FIRST = ("test_train_evaluate.py", "test_zoo.py", "test_render.py", "test_envs.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(LONGEST_FIRST)))  # stable sort
