"""TalHouseEnv against a real tal-server: the Gymnasium checker, seeding, clone / snapshot /
restore, episodes, goals and rewards, the local server's lifetime.
"""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import tal_gym  # noqa: F401  (registers tal/House-v0)
from tal_gym import ServerError, TalHouseEnv


def same(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_check_env_passes(server):
    env = gymnasium.make("tal/House-v0", address=server)
    check_env(env.unwrapped)
    env.close()


def test_observations_fit_the_space_and_describe_the_house(server):
    env = TalHouseEnv(address=server)
    obs, info = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert info == {"has_goal": False, "goal_reached": False}
    assert obs["states"].shape == (36, 28) and obs["adjacency"].shape == (4, 36, 36)
    assert gymnasium.spaces.flatten(env.observation_space, obs).ndim == 1
    index = env.action_id("pickNplaceAonB(book, table2)")
    assert env.action_text(index) == "pickNplaceAonB(book, table2)"
    obs, reward, terminated, truncated, info = env.step(index)
    names = env.unwrapped._connection.node_names
    book, table2 = names.index("book"), names.index("table2")
    assert obs["adjacency"][2, book, table2] == 1, "book On table2"
    assert info["ok"] and info["failure"] == "" and info["action"] == "pickNplaceAonB(book, table2)"
    assert (reward, terminated, truncated) == (0.0, False, False)
    env.close()


def test_the_same_seed_gives_the_same_observations(server):
    a, b, c = (TalHouseEnv(address=server) for _ in range(3))
    obs_a, _ = a.reset(seed=3)
    obs_b, _ = b.reset(seed=3)
    obs_c, _ = c.reset(seed=4)
    assert same(obs_a, obs_b)
    assert not np.array_equal(obs_a["positions"], obs_c["positions"])
    rng = np.random.default_rng(0)
    for action in rng.integers(0, a.action_space.n, size=25):
        ra, rb = a.step(action), b.step(action)
        assert same(ra[0], rb[0]) and ra[1:] == rb[1:]
    # Seedless resets draw their server seed from the env's RNG, so they reproduce too.
    assert same(a.reset(seed=9)[0], b.reset(seed=9)[0])
    assert same(a.reset()[0], b.reset()[0])
    for env in (a, b, c):
        env.close()


def test_clone_snapshot_and_restore_round_trip(server):
    env = TalHouseEnv(address=server)
    env.reset(seed=1)
    for text in ("pickNplaceAonB(book, table2)", "pushTo(chair, table)"):
        env.step(env.action_id(text))
    twin = env.clone()
    saved = env.snapshot()
    assert saved[:8] == b"TALSNAP\0"
    texts = ("pushTo(box, stick)", "pickNplaceAonB(cube_red, tray)", "moveTo(fridge)", "changeState(fridge, open)")
    plan = [env.action_id(t) for t in texts]
    first = [env.step(a) for a in plan]
    assert [twin.step(a)[1:] for a in plan] == [r[1:] for r in first]
    restored_obs = env.restore(saved)
    assert same(restored_obs, twin.restore(saved))
    again = [env.step(a) for a in plan]
    twin_again = [twin.step(a) for a in plan]
    assert sum(r[4]["ok"] for r in first) >= 3, "the plan must do real work"
    assert all(same(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(first, again)), "a restore replays exactly"
    assert all(same(x[0], y[0]) and x[1:] == y[1:] for x, y in zip(again, twin_again)), "so does the clone"
    twin.close()
    env.close()


def test_a_random_agent_episode_ends_at_the_step_limit(server):
    env = TalHouseEnv(address=server, step_limit=20)
    env.reset(seed=2)
    env.action_space.seed(2)
    steps, truncated, terminated = 0, False, False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert reward == 0.0 and isinstance(info["failure"], str)
    assert (steps, truncated, terminated) == (20, True, False)
    env.close()


def test_a_goal_gives_reward_and_ends_the_episode(server):
    env = TalHouseEnv(address=server)
    env.reset(seed=4)
    scout = env.clone()
    scout.step(scout.action_id("pickNplaceAonB(book, table2)"))
    goal = scout.snapshot()
    scout.close()
    obs, info = env.reset(seed=4, options={"goal": goal})
    assert info["has_goal"] and not info["goal_reached"] and "book" in info["task_objects"]
    # The goal check at the start: the book's place is measured from its support in the goal,
    # and only a place names a reference.
    books = [d for d in info["mismatch_details"] if d["object"] == "book"]
    assert books and [d["message"] for d in info["mismatch_details"]] == list(info["mismatches"])
    for d in books:
        assert d["reference"] == ("table2" if "from its goal place" in d["message"] else ""), d
    assert any(d["reference"] == "table2" for d in books), books
    _, reward, terminated, truncated, info = env.step(env.action_id("moveTo(couch)"))
    assert (reward, terminated) == (0.0, False) and info["mismatches"]
    assert len(info["mismatch_details"]) == len(info["mismatches"])
    _, reward, terminated, truncated, info = env.step(env.action_id("pickNplaceAonB(book, table2)"))
    assert (reward, terminated, truncated) == (1.0, True, False) and info["goal_reached"]
    # The goal may also come base64-encoded (as in JSON task files), with its own step limit.
    import base64

    env.reset(seed=4, options={"task": {"goal": base64.b64encode(goal).decode(), "step_limit": 1}})
    assert env.step(env.action_id("moveTo(couch)"))[3] is True, "truncated after one step"
    env.close()


def test_a_goal_of_facts_is_checked_as_written(server):
    env = TalHouseEnv(address=server)
    _, info = env.reset(seed=4, options={"goal_facts": ["book On table2", "not book Inside fridge"]})
    assert info["has_goal"] and not info["goal_reached"] and info["unmet_facts"] == ("book On table2",)
    _, reward, terminated, _, info = env.step(env.action_id("pickNplaceAonB(book, table2)"))
    assert (reward, terminated) == (1.0, True) and info["unmet_facts"] == ()
    with pytest.raises(ServerError) as refused:
        env.reset(seed=4, options={"goal_facts": ["book Onn table2"]})
    assert refused.value.code == "INVALID_ARGUMENT" and "`Onn` is not a relation" in refused.value.message
    with pytest.raises(ValueError, match="list of fact strings"):
        env.reset(options={"goal_facts": "book On table2"})
    with pytest.raises(ValueError, match="not both"):
        env.reset(options={"goal_facts": ["book On table2"], "goal": b"x"})
    env.close()


def test_failures_can_terminate(server):
    env = TalHouseEnv(address=server, terminate_on_failure=True)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(env.action_id("pick(milk)"))
    assert terminated and not info["ok"] and info["failure"] == "too_far" and "move to it first" in info["message"]
    env.close()


def test_a_local_server_is_started_and_stopped(server_bin):
    env = TalHouseEnv()
    local = env.unwrapped._connection.local
    assert local is not None and local.process.poll() is None
    env.reset(seed=0)
    twin = env.clone()
    env.close()
    assert local.process.poll() is None, "the clone still uses the server"
    twin.step(0)
    twin.close()
    assert local.process.poll() is not None, "closing the last env stops the local server"
    twin.close()
    env.close()  # idempotent
