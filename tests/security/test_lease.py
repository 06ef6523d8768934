"""The lease's rules on their own: who may take, keep and give up the robot."""

from __future__ import annotations

from zgrasp.common.messages import EpisodeEvent
from zgrasp.common.messages.lease import NO_CREDENTIAL, Credential, Lease, LeaseGuard, read_credential


def begin_of(lease: Lease) -> Credential:
    return read_credential({"lease": lease.on_publication(EpisodeEvent(episode_id="e", phase="begin"))})


def end_of(lease: Lease) -> Credential:
    return read_credential({"lease": lease.on_publication(EpisodeEvent(episode_id="e", phase="end"))})


def test_only_the_owner_commands_and_ends_the_episode():
    guard, owner, other = LeaseGuard(), Lease.new(exclusive=True), Lease.new(exclusive=True)
    assert guard.begin("ep1", begin_of(owner))
    assert not guard.begin("ep2", begin_of(other)) and guard.held.episode_id == "ep1"
    assert "ep1" in guard.refusal("gripper/command", NO_CREDENTIAL)
    assert guard.refusal("gripper/command", Credential(key=other.key)) is not None
    assert guard.refusal("gripper/command", Credential(key=owner.key)) is None
    assert guard.refusal("sim/arm/state", NO_CREDENTIAL) is None  # reads stay open
    assert not guard.end(NO_CREDENTIAL) and not guard.end(Credential(key=owner.id))  # the public id is no key
    assert guard.end(end_of(owner)) and guard.held is None
    assert guard.refusal("gripper/command", NO_CREDENTIAL) is None


def test_a_new_episode_replaces_a_lease_whose_end_was_lost_only_with_the_old_key():
    guard, first = LeaseGuard(), Lease.new(exclusive=True)
    guard.begin("ep1", begin_of(first))
    assert not guard.begin("forged", begin_of(Lease.new(exclusive=True, previous=Lease.new(exclusive=True))))
    assert guard.begin("ep2", begin_of(Lease.new(exclusive=True, previous=first)))
    assert guard.held.episode_id == "ep2"


def test_unleased_episodes_never_block_and_jogging_mode_refuses_nothing():
    guard = LeaseGuard()
    assert guard.begin("forged", NO_CREDENTIAL)  # someone's begin without a lease
    jog = Lease.new(exclusive=False)
    assert guard.begin("ep", begin_of(jog))
    assert guard.refusal("arm/move", NO_CREDENTIAL) is None
    assert not guard.end(NO_CREDENTIAL) and guard.end(end_of(jog))


def test_the_owner_going_away_frees_the_robot():
    guard = LeaseGuard()
    guard.begin("ep", begin_of(Lease.new(exclusive=True)))
    assert guard.release() and guard.held is None and not guard.release()


def test_malformed_credentials_count_as_none():
    for entry in ("x", 7, {"key": 7}, {"key": "../../x"}, {"id": "g" * 64}, [1]):
        assert read_credential({"lease": entry}) == NO_CREDENTIAL
