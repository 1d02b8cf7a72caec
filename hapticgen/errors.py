"""Exceptions raised by hapticgen.

Every exception subclasses a built-in, so callers can catch either the
specific hapticgen class or the usual Python one (the python-control
convention).
"""

from __future__ import annotations


class HapticgenError(Exception):
    """Base class of all hapticgen errors."""


class DeviceError(HapticgenError, ValueError):
    """A device description is malformed or physically inconsistent.

    Parameters
    ----------
    source : str
        The file (or built-in name) the description came from.
    problems : list of str
        Every problem found, each naming the element it concerns
        (link, joint, key) with what was expected and what was found.
    """

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = str(source)
        self.problems = list(problems)
        lines = [f"{self.source}: invalid device description ({len(self.problems)} problem(s))"]
        lines += [f"  - {p}" for p in self.problems]
        super().__init__("\n".join(lines))


class DerivationError(HapticgenError, ArithmeticError):
    """The symbolic derivation cannot proceed (e.g. a singular loop closure)."""


class DerivationLimitError(DerivationError, ValueError):
    """A device is larger than the derivation's documented size limit (:class:`hapticgen.progress.DerivationLimits`).

    Raised before the expensive work starts (the number of movable joints), or between stages (the terms of
    the mass matrix); nothing is derived further and nothing is cached.

    Parameters
    ----------
    source : str
        The device's name and file (or built-in name).
    found : str
        What was found, e.g. ``"30 movable joints"``.
    limit : str
        The limit exceeded, e.g. ``"at most 9 movable joints (DerivationLimits.max_joints)"``.
    estimate : str
        The estimated time and memory of the whole derivation, as text.
    option : str
        How to raise the limit (the command-line option and the Python argument).
    """

    def __init__(self, source: str, found: str, limit: str, estimate: str, option: str) -> None:
        self.source, self.found, self.limit, self.estimate, self.option = str(source), found, limit, estimate, option
        super().__init__(f"{self.source}: {found}, more than the derivation's size limit of {limit}. {estimate} "
                         f"Nothing was derived or cached; {option}.")


class SingularWorkspaceError(HapticgenError, ValueError):
    """The declared (or default) workspace holds configurations where M, J or Phi_p is singular.

    Parameters
    ----------
    source : str
        The device file (or built-in name).
    workspace : str
        The workspace as text (``"none declared (joint box [-pi, pi])"`` when omitted).
    singularities : list of str
        Each singular configuration: what is singular, the joint values, the measure.
    """

    def __init__(self, source: str, workspace: str, singularities: list[str]) -> None:
        self.source = str(source)
        self.workspace = workspace
        self.singularities = list(singularities)
        lines = [f"{self.source}: the workspace ({workspace}) holds {len(self.singularities)} singular "
                 "configuration(s), where the dynamics cannot be inverted:"]
        lines += [f"  - {s}" for s in self.singularities[:5]]
        if len(self.singularities) > 5:
            lines.append(f"  - ... and {len(self.singularities) - 5} more")
        lines.append("  declare a `workspace:` in the device file that avoids them (see docs/device-format.md); "
                     "`hapticgen verify` lists them")
        super().__init__("\n".join(lines))


class PropertyError(HapticgenError, AssertionError):
    """A property the controller relies on does not hold."""
