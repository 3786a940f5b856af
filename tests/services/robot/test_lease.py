"""The per-effector lease, in process: who may command which effector, and every change told.

The rules one by one, then a property test: any sequence of requests, liveliness changes,
commands and silences keeps every effector with at most one holder, gives nobody an effector
someone else holds (the supervisor apart), grants nothing to a sender without a live token, and
names in a change every effector whose holder changed — what the robot freezes.
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.services.robot.lease import Lease

TALOS = ("left_foot", "right_foot", "left_hand", "right_hand")
KEY = "a-supervisor-key"


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def lease(*alive: str, key: str | None = KEY) -> tuple[Lease, Clock]:
    clock = Clock()
    result = Lease(TALOS, idle_timeout=2.0, supervisor_key=key, clock=clock)
    for name in alive:
        result.liveliness(name, True)
    return result, clock


def texts(lease_: Lease) -> list[str]:
    return [change.text for change in lease_.drain_changes()]


def test_two_operators_hold_one_hand_each_and_neither_takes_the_others():
    hands, _ = lease("alice", "bob")
    alice = hands.acquire("alice", 0, ["left_hand"])
    bob = hands.acquire("bob", 0, ["right_hand"])
    assert alice.granted and bob.granted and alice.token != bob.token
    assert alice.effectors == ("left_hand",) and bob.effectors == ("right_hand",)
    assert hands.holders() == {"left_hand": "alice", "right_hand": "bob"} and hands.summary() == "alice, bob"
    assert texts(hands) == ["lease: left_hand granted to operator alice", "lease: right_hand granted to operator bob"]
    refused = hands.acquire("bob", bob.token, ["left_hand", "left_foot"])  # all or nothing
    assert not refused.granted and refused.reason == "left_hand held by operator alice" and refused.effectors == ("right_hand",)
    assert hands.holders() == {"left_hand": "alice", "right_hand": "bob"} and texts(hands) == []
    assert hands.effectors_of("bob", bob.token) == {"right_hand"} and hands.effectors_of("bob", alice.token) == set()
    assert hands.not_held("left_hand") == "left_hand is held by operator alice"
    assert hands.not_held("left_foot") == "nobody holds left_foot: acquire it first"


def test_empty_means_every_effector_and_asking_again_returns_the_same_token():
    everything, _ = lease("alice", "bob")
    first = everything.acquire("alice", 0)
    assert first.granted and first.effectors == TALOS
    again = everything.acquire("alice", first.token)
    assert again.granted and again.reason == "granted (already held)" and again.token == first.token
    assert not everything.acquire("bob", 0).granted
    # The holder's name without its token is anybody.
    forged = everything.acquire("alice", 0, ["left_hand"])
    assert not forged.granted and "held by operator alice" in forged.reason
    # Nor for a free effector: her token is never handed to whoever writes her name.
    everything.release("alice", first.token, ["left_foot"])
    stolen = everything.acquire("alice", 0, ["left_foot"])
    assert not stolen.granted and stolen.token == 0 and "needs its token" in stolen.reason
    assert everything.admit("alice", 12345, 0.0) == "wrong lease token"
    assert everything.admit("bob", first.token, 0.0) == "not the lease holder (alice)"
    assert everything.admit("alice", first.token, 0.0) is None


def test_a_holder_extends_its_set_with_its_token_and_releases_part_or_all_of_it():
    arms, _ = lease("alice")
    first = arms.acquire("alice", 0, ["left_hand"])
    more = arms.acquire("alice", first.token, ["right_hand"])
    assert more.token == first.token and more.effectors == ("left_hand", "right_hand")
    texts(arms)
    assert not arms.release("alice", first.token, ["left_foot"]).granted  # not hers
    assert not arms.release("alice", 1, ["left_hand"]).granted  # not her token
    part = arms.release("alice", first.token, ["left_hand"])
    assert part.granted and part.effectors == ("right_hand",) and arms.tokens == {first.token}
    assert texts(arms) == ["lease: operator alice released left_hand"]
    rest = arms.release("alice", first.token)
    assert rest.granted and rest.effectors == () and arms.tokens == frozenset() and arms.holders() == {}


def test_no_grant_without_a_live_liveliness_token_nor_for_unknown_effectors():
    ghosts, _ = lease("alice")
    refused = ghosts.acquire("ghost", 0, ["left_hand"])
    assert not refused.granted and "alive/operator/ghost" in refused.reason
    unknown = ghosts.acquire("alice", 0, ["left_hand", "tail"])
    assert not unknown.granted and unknown.reason == "unknown effector 'tail'"
    assert ghosts.holders() == {} and texts(ghosts) == []


def test_losing_one_holder_ends_only_its_grant_and_says_why():
    hands, clock = lease("alice", "bob")
    alice = hands.acquire("alice", 0, ["left_hand", "left_foot"])
    bob = hands.acquire("bob", 0, ["right_hand"])
    texts(hands)
    hands.liveliness("bob", False)
    changes = hands.drain_changes()
    assert [(c.effectors, c.text) for c in changes] == [
        (("right_hand",), "lease: operator bob lost right_hand (liveliness token gone)")
    ]
    assert hands.holders() == {"left_foot": "alice", "left_hand": "alice"} and hands.tokens == {alice.token}
    assert hands.admit("bob", bob.token, 0.0) == "not the lease holder (alice); bob lost its lease: liveliness token gone"
    # Silence ends a grant too: alice heard at 1.5 s, carol never after her grant at 0.
    hands.liveliness("carol", True)
    hands.acquire("carol", 0, ["right_hand"])
    texts(hands)
    clock.now = 1.5
    assert hands.admit("alice", alice.token, 1.5) is None
    hands.expire_idle(2.5)
    assert texts(hands) == ["lease: operator carol lost right_hand (no command for 2.0 s)"]
    assert hands.holders() == {"left_foot": "alice", "left_hand": "alice"}
    hands.expire_idle(3.6)
    assert texts(hands) == ["lease: operator alice lost left_foot, left_hand (no command for 2.0 s)"]


def test_a_grant_made_before_the_loop_runs_is_timed_from_the_loops_start():
    """A robot still waiting for its adapter answers the lease; its loop starts 3 s later: the
    holder's silence meanwhile was the robot's, and must not end the grant at the first tick."""
    hands, clock = lease("alice")
    hands.acquire("alice", 0, [])
    clock.now = 3.0
    hands.restart_idle_clocks(clock.now)
    hands.expire_idle(3.0)
    assert texts(hands) == ["lease: left_foot, right_foot, left_hand, right_hand granted to operator alice"]
    hands.expire_idle(5.1)
    assert texts(hands) == ["lease: operator alice lost left_foot, right_foot, left_hand, right_hand (no command for 2.0 s)"]


def test_the_supervisor_takes_everything_with_the_key_only():
    robot, _ = lease("alice", "bob", "carol")
    alice = robot.acquire("alice", 0, ["left_hand"])
    bob = robot.acquire("bob", 0, ["right_hand", "right_foot"])
    texts(robot)
    assert robot.acquire("carol", 0, [], True, "guess").reason == "wrong supervisor key"
    assert robot.acquire("carol", 0, [], True, "").reason == "wrong supervisor key"
    assert "left_hand held by operator alice" in robot.acquire("carol", 0, [], False, KEY).reason  # the key is no flag
    assert robot.holders() == {"right_foot": "bob", "left_hand": "alice", "right_hand": "bob"} and texts(robot) == []
    carol = robot.acquire("carol", 0, [], True, KEY)
    assert carol.granted and carol.effectors == TALOS and robot.tokens == {carol.token}
    assert texts(robot) == [
        "lease: operator bob lost right_foot, right_hand (preempted by supervisor carol)",
        "lease: operator alice lost left_hand (preempted by supervisor carol)",
        "lease: left_foot, right_foot, left_hand, right_hand granted to supervisor carol",
    ]
    assert robot.admit("alice", alice.token, 0.0) == (
        "not the lease holder (carol); alice lost its lease: preempted by supervisor carol"
    )
    assert robot.admit("bob", bob.token, 0.0).endswith("preempted by supervisor carol")
    assert robot.acquire("alice", 0, ["left_hand"]).reason == "left_hand held by supervisor carol"
    robot.release("carol", carol.token)
    assert robot.acquire("alice", 0, ["left_hand"]).granted


def test_without_a_key_there_is_no_supervisor():
    robot, _ = lease("alice", "carol", key=None)
    robot.acquire("alice", 0)
    refused = robot.acquire("carol", 0, [], True, "anything")
    assert not refused.granted and "without a supervisor key" in refused.reason
    assert robot.holders()["left_hand"] == "alice"


def test_a_supervisor_preempts_only_what_it_names_and_a_partial_loser_keeps_the_rest():
    robot, _ = lease("alice", "carol")
    alice = robot.acquire("alice", 0, ["left_hand", "right_hand"])
    robot.acquire("carol", 0, ["left_hand"], True, KEY)
    assert robot.holders() == {"left_hand": "carol", "right_hand": "alice"}
    assert robot.admit("alice", alice.token, 0.0) is None  # she still drives her right hand
    assert robot.effectors_of("alice", alice.token) == {"right_hand"}


# --- any sequence ------------------------------------------------------------------------------

NAMES = ("alice", "bob", "carol")
SUBSETS = st.lists(st.sampled_from(TALOS), unique=True, max_size=4)
OPERATIONS = st.one_of(
    st.tuples(st.just("acquire"), st.sampled_from(NAMES), SUBSETS, st.booleans()),  # with its token or 0
    st.tuples(st.just("supervise"), st.sampled_from(NAMES), SUBSETS, st.sampled_from([KEY, "wrong"])),
    st.tuples(st.just("release"), st.sampled_from(NAMES), SUBSETS, st.booleans()),
    st.tuples(st.just("alive"), st.sampled_from(NAMES), st.just([]), st.booleans()),
    st.tuples(st.just("command"), st.sampled_from(NAMES), st.just([]), st.booleans()),
    st.tuples(st.just("wait"), st.just(""), st.just([]), st.sampled_from([0.5, 1.5, 2.5])),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(OPERATIONS, max_size=30))
def test_any_sequence_keeps_the_lease_sound(operations):
    robot, clock = lease()
    tokens: dict[str, int] = {}  # the token each client last got
    for kind, name, subset, flag in operations:
        before = robot.holders()
        alive_before = set(robot.alive)
        token = tokens.get(name, 0)
        if kind == "acquire":
            decision = robot.acquire(name, token if flag else 0, subset)
        elif kind == "supervise":
            decision = robot.acquire(name, token, subset, True, flag)
        elif kind == "release":
            decision = robot.release(name, token if flag else 0, subset)
        elif kind == "alive":
            robot.liveliness(name, flag)
            decision = None
        elif kind == "command":
            held = robot.effectors_of(name, token)
            assert (robot.admit(name, token, clock.now) is None) == bool(held)
            decision = None
        else:
            clock.now += flag
            robot.expire_idle(clock.now)
            decision = None
        if decision is not None and decision.token:
            # A token is new, or the one presented: never another holder's.
            assert decision.token == token or decision.token not in tokens.values()
            tokens[name] = decision.token
        after = robot.holders()
        changed = {e for e in TALOS if before.get(e) != after.get(e)}
        # Every effector that changed hands is named in a change: the robot freezes it.
        assert changed <= {e for change in robot.drain_changes() for e in change.effectors}
        # Nobody takes an effector another holds, but the supervisor with the key.
        supervised = kind == "supervise" and flag == KEY and decision.granted
        for effector in changed:
            if after.get(effector) is not None and before.get(effector) is not None:
                assert supervised and after[effector] == name
        # Grants go to live senders only; a refusal changes nothing.
        for effector in changed:
            if after.get(effector) is not None:
                assert after[effector] in alive_before and decision is not None and decision.granted
        if decision is not None and not decision.granted:
            assert not changed
        # One token per holder, the set the inbox checks; each holder's token is the one it got.
        holders = set(after.values())
        assert robot.tokens == {tokens[holder] for holder in holders} and 0 not in robot.tokens
        for holder in NAMES:
            assert robot.effectors_of(holder, tokens.get(holder, 0)) == {e for e, h in after.items() if h == holder}
