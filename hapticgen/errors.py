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
