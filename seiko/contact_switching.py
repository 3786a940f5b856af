"""Making and breaking contacts smoothly, and push mode (§7.3, §7.4).

Per effector: DISABLED → (enable) → ENABLING → ENABLED → (disable) → DISABLING → DISABLED.

- **Enable** (disabled effectors only): the contact frame ``C`` of a point is set (preset
  normal, else the frame's z), the pose target becomes the current pose, the normal-force
  bounds become ``[0, f_max]``. While ENABLING, the floor ratchets up behind the state force::

      if f_min < f_min_desired and f_n > f_min + 0.01:  f_min := min(f_n − 0.01, f_min_desired)

  so the load never comes back down. Beyond the reference (which waits for the torque term to
  load the contact, possibly forever), the normal force is also pulled explicitly toward
  ``f_min_desired`` with the disabling weight, so it ramps at the force-rate limit as far as
  feasibility allows. ENABLED once the floor reaches its desired minimum; then the target goes
  back to zero and the optimizer shares the load freely above the floor.
- **Disable** (enabled, not already disabling): refused when the contacts that would remain
  cannot hold a floating base up (``seiko.support``: no three non-collinear support points, or
  on flat ground a support polygon with no room for the CoM margin — a quadruped on two feet).
  Otherwise the wrench weight becomes the disabling weight times the normalization vector,
  pulling the wrench to zero at the force-rate limit while equilibrium moves the load to the
  other contacts; the floor drops to 0, and the QP keeps the balance margins on the remaining
  support. The contact is **released** once ``f_n < dt·force_rate`` and the CoM has its margin
  over the remaining support. Beyond the reference: if that does not happen within the timeout
  (the other contacts cannot carry the load), the request is abandoned, the contact reverts to
  ENABLING (its floor ratchets back up) and the event is reported.
- **Push mode** (enabled, not disabling): the wrench target is the state wrench at activation
  with its normal component driven by a rate command through ``FilterVelCommand``; weight
  ``weight_push`` on every component. Turning it off restores the zero target and the enabled
  weight.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from seiko.contact import ContactPhase, EffectorState
from seiko.filters import FilterVelCommand, VelCommandParams
from seiko.seiko_qp import SeikoQP
from seiko.support import support_problem

RATCHET_MARGIN = 0.01  # N
# The explicit loading target sits this much above the desired floor, so the ratchet (which
# trails the force by RATCHET_MARGIN) reaches the floor instead of stalling just below it.
LOADING_OVERSHOOT = 0.5  # N


@dataclass
class SwitchState:
    """Switching bookkeeping of one effector."""

    phase: ContactPhase = ContactPhase.DISABLED
    push: bool = False
    disable_deadline: float = 0.0
    normal_force_velocity: float = 0.0  # N/s, consumed once per update
    force_filter: FilterVelCommand | None = None
    push_target: np.ndarray = field(default_factory=lambda: np.zeros(6))


class ContactSwitching:
    """The state machine of every effector of a ``SeikoQP``."""

    def __init__(
        self,
        seiko: SeikoQP,
        force_filter: VelCommandParams = VelCommandParams(),
        disable_timeout_factor: float = 2.0,
        disable_timeout_margin: float = 3.0,
    ) -> None:
        """A disable must complete within ``factor · f_n / force_rate + margin`` seconds of the
        request: twice the time the rate limit needs to unload ``f_n``, plus a margin."""
        self.seiko = seiko
        self.force_filter_params = force_filter
        self.disable_timeout_factor = disable_timeout_factor
        self.disable_timeout_margin = disable_timeout_margin
        self.states = {name: SwitchState() for name in seiko.effectors}
        self.released: list[str] = []  # released in the last update

    def phase(self, name: str) -> ContactPhase:
        return self.states[name].phase

    def start_enabled(self, name: str) -> None:
        """Make ``name`` a fully loaded contact at reset (the static ID then loads it)."""
        effector = self.seiko.effectors[name]
        self.seiko.set_contact(name, True)
        effector.normal_force_min = effector.spec.normal_force[0]
        effector.normal_force_max = effector.spec.normal_force[1]
        self._enabled_weights(effector)
        self.states[name] = SwitchState(phase=ContactPhase.ENABLED)

    def start_disabled(self, name: str) -> None:
        self.seiko.set_releasing(name, False)
        self.seiko.set_contact(name, False)
        self._enabled_weights(self.seiko.effectors[name])
        self.states[name] = SwitchState(phase=ContactPhase.DISABLED)

    # --- requests (return None when accepted, else the reason) ---------------------------------

    def request_enable(self, name: str) -> str | None:
        state = self.states[name]
        if state.phase is ContactPhase.DISABLING:
            return f"{name}: cannot enable while disabling"
        if state.phase is not ContactPhase.DISABLED:
            return f"{name}: already in contact"
        effector = self.seiko.effectors[name]
        self.seiko.set_contact(name, True)
        self._loading_weights(effector)
        effector.normal_force_min = 0.0
        effector.normal_force_max = effector.spec.normal_force[1]
        state.phase = ContactPhase.ENABLING
        state.push = False
        return None

    def request_disable(self, name: str, time: float) -> str | None:
        state = self.states[name]
        if state.phase is ContactPhase.DISABLING:
            return f"{name}: already disabling"
        if state.phase is ContactPhase.DISABLED:
            return f"{name}: not in contact"
        others = [
            c for c in self.seiko.contacts
            if c.name != name and self.states[c.name].phase is not ContactPhase.DISABLING
        ]
        if self.seiko.robot.floating_base:
            if not others:
                return f"{name}: it is the only contact; the robot would have no support"
            poses = [c.support_pose() for c in others]
            problem = support_problem(poses, [rotation[:, 2] for _, _, rotation in poses], self.seiko.com_margin)
            if problem is not None:
                return f"{name}: cannot release it: {problem}"
        effector = self.seiko.effectors[name]
        effector.wrench_target = np.zeros(effector.size)
        effector.wrench_weight = effector.spec.weight_wrench_disabling * effector.normalization
        effector.normal_force_min = 0.0
        effector.normal_force_max = effector.spec.normal_force[1]
        rate = effector.spec.force_rate
        self.seiko.set_releasing(name, True)
        state.phase = ContactPhase.DISABLING
        state.push = False
        state.disable_deadline = (
            time + self.disable_timeout_factor * max(effector.normal_force, 0.0) / rate + self.disable_timeout_margin
        )
        return None

    def set_push(self, name: str, on: bool) -> str | None:
        state = self.states[name]
        effector = self.seiko.effectors[name]
        if not on:
            if state.push:
                state.push = False
                if state.phase is ContactPhase.ENABLING:
                    self._loading_weights(effector)
                else:
                    self._enabled_weights(effector)
            return None
        if state.phase not in (ContactPhase.ENABLED, ContactPhase.ENABLING):
            return f"{name}: push mode needs an enabled contact"
        state.push = True
        state.push_target = effector.wrench.copy()
        state.force_filter = FilterVelCommand(self.force_filter_params)
        effector.wrench_weight = np.full(effector.size, effector.spec.weight_push)
        return None

    def set_normal_force_velocity(self, name: str, velocity: float) -> None:
        """Rate (N/s) at which push mode should change the normal force; consumed once."""
        self.states[name].normal_force_velocity = float(velocity)

    # --- per cycle ----------------------------------------------------------------------------

    def update(self, time: float, dt: float) -> list[str]:
        """Advance every effector's state machine; returns the events of this cycle.

        ``released`` then lists the effectors released in this cycle."""
        events: list[str] = []
        self.released = []
        for name, state in self.states.items():
            effector = self.seiko.effectors[name]
            if state.phase is ContactPhase.ENABLING:
                self._ratchet(effector)
                if effector.normal_force_min >= effector.spec.normal_force[0]:
                    state.phase = ContactPhase.ENABLED
                    if not state.push:
                        self._enabled_weights(effector)
                    events.append(f"{name}: contact enabled")
            elif state.phase is ContactPhase.DISABLING:
                unloaded = effector.normal_force < dt * effector.spec.force_rate
                if unloaded and self.seiko.release_margin() >= self.seiko.com_margin:
                    self.seiko.set_releasing(name, False)
                    self.seiko.set_contact(name, False)
                    self._enabled_weights(effector)
                    state.phase = ContactPhase.DISABLED
                    self.released.append(name)
                    events.append(f"{name}: contact released")
                elif time > state.disable_deadline:
                    self.seiko.set_releasing(name, False)
                    self._loading_weights(effector)
                    state.phase = ContactPhase.ENABLING
                    why = (
                        f"the centre of mass did not get {self.seiko.com_margin * 1e3:.0f} mm inside the remaining support"
                        if unloaded else f"at {effector.normal_force:.1f} N the other contacts cannot carry the load"
                    )
                    events.append(f"{name}: disable timed out ({why}); contact kept")
            if state.push and state.force_filter is not None:
                target = state.force_filter.update(dt, state.normal_force_velocity, effector.normal_force)
                effector.wrench_target = state.push_target.copy()
                effector.wrench_target[2] = target
            state.normal_force_velocity = 0.0
        return events

    def _ratchet(self, effector: EffectorState) -> None:
        desired = effector.spec.normal_force[0]
        if effector.normal_force_min < desired and effector.normal_force > effector.normal_force_min + RATCHET_MARGIN:
            effector.normal_force_min = min(effector.normal_force - RATCHET_MARGIN, desired)

    @staticmethod
    def _loading_weights(effector: EffectorState) -> None:
        """Pull the normal force toward its desired minimum (tangential parts stay at zero)."""
        effector.wrench_target = np.zeros(effector.size)
        effector.wrench_target[2] = effector.spec.normal_force[0] + LOADING_OVERSHOOT
        effector.wrench_weight = effector.spec.weight_wrench * effector.normalization
        effector.wrench_weight[2] = effector.spec.weight_wrench_disabling * effector.normalization[2]

    @staticmethod
    def _enabled_weights(effector: EffectorState) -> None:
        effector.wrench_target = np.zeros(effector.size)
        effector.wrench_weight = effector.spec.weight_wrench * effector.normalization
