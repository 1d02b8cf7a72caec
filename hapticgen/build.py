"""Build stage: write generated files atomically, compile them, load them with ctypes.

This and the CLI are the only modules that touch the disk (besides the
derivation cache).
"""

from __future__ import annotations

import ctypes
import os
import shutil
import subprocess
import tempfile
from typing import TYPE_CHECKING

import numpy as np

from .errors import HapticgenError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Werror"]


class BuildError(HapticgenError, RuntimeError):
    """The C compiler failed; the message quotes the command and its output."""


def write_files(files: dict, out_dir: str) -> list:
    """Write ``files`` (name -> text) into ``out_dir`` atomically.

    Everything is written into a temporary sibling directory first; then each file that already exists
    in ``out_dir`` is moved aside into that directory and the new one moved into place (``os.replace``,
    atomic per file).  If a move fails part way (a full or read-only disk), the files already moved are
    taken back and the old ones restored, so on any error ``out_dir`` is left as it was.

    Returns
    -------
    list of str
        The paths written, in the order of ``files``.
    """
    out_dir = os.path.abspath(out_dir)
    parent = os.path.dirname(out_dir) or "."
    os.makedirs(parent, exist_ok=True)
    tmp = tempfile.mkdtemp(prefix=".hapticgen-", dir=parent)
    created_dir = not os.path.isdir(out_dir)
    moved: list = []   # (target, backup or None) in the order they were replaced
    try:
        for name, text in files.items():
            with open(os.path.join(tmp, name), "w", encoding="utf-8", newline="\n") as fh:
                fh.write(text)
        os.makedirs(out_dir, exist_ok=True)
        for k, name in enumerate(files):
            target = os.path.join(out_dir, name)
            backup = None
            if os.path.lexists(target):
                backup = os.path.join(tmp, f".old-{k}")
                os.replace(target, backup)
            moved.append((target, backup))
            os.replace(os.path.join(tmp, name), target)
        return [t for t, _ in moved]
    except BaseException:
        _roll_back(moved, out_dir if created_dir else None)
        raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _roll_back(moved: list, created_dir: str | None) -> None:
    """Undo the moves of :func:`write_files`: new files removed, old ones put back, a new directory removed."""
    for target, backup in reversed(moved):
        try:
            if os.path.lexists(target) and (backup is None or os.path.lexists(backup)):
                os.remove(target)
            if backup is not None and os.path.lexists(backup):
                os.replace(backup, target)
        except OSError:
            pass
    if created_dir is not None:
        try:
            os.rmdir(created_dir)
        except OSError:
            pass


def compiler() -> str:
    """The C compiler: ``$CC``, else ``cc``, else ``gcc``."""
    return os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or "cc"


def compile_shared(sources: list, out: str, extra_flags: list | None = None, include: str | None = None) -> str:
    """Compile C sources into a shared library; raise BuildError with the compiler output."""
    cmd = [compiler(), *CFLAGS, "-fPIC", "-shared", *(extra_flags or [])]
    if include:
        cmd += ["-I", include]
    cmd += [*sources, "-o", out, "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"C compilation failed: {' '.join(cmd)}\n{res.stdout}{res.stderr}")
    return out


def _ctype(ctx):
    return ctypes.c_float if ctx["scalar"] == "float" else ctypes.c_double


def _struct(name: str, fields: list, real) -> type:
    cf = []
    for f in fields:
        base = real if f["ctype"] == "hg_real" else ctypes.c_int
        cf.append((f["name"], base * f["length"] if f["length"] else base))
    return type(name, (ctypes.Structure,), {"_fields_": cf})


class Controller:
    """A compiled controller, loaded with ctypes (for tests and the simulator).

    Attributes
    ----------
    params, state : ctypes.Structure
        Live structs passed to every call (edit ``params`` fields directly).
    """

    def __init__(self, lib_path: str, ctx: dict, workdir: str | None = None) -> None:
        self.ctx = ctx
        self.workdir = workdir
        self.lib = ctypes.CDLL(lib_path)
        self.real = _ctype(ctx)
        self.np_real = np.float32 if ctx["scalar"] == "float" else np.float64
        self.Params = _struct("Params", ctx["params"], self.real)
        self.State = _struct("State", ctx["state"], self.real)
        p = ctx["prefix"]
        self._fn = {k: getattr(self.lib, f"{p}_{k}") for k in
                    ("default_params", "init", "step", "control", "kinematics", "regressor", "forward_dynamics",
                     "forward_dynamics_theta", "velocity_init", "velocity_update", "check_params", "param_name")}
        for k in ("init", "step", "control", "kinematics", "regressor", "forward_dynamics", "forward_dynamics_theta",
                  "check_params"):
            self._fn[k].restype = ctypes.c_int
        self._fn["param_name"].restype = ctypes.c_char_p
        self.params = self.Params()
        self.default_params()
        self.state = self.State()
        self.init()
        self.nq, self.nx, self.np = ctx["nq"], ctx["nx"], ctx["np"]
        self._qp = (self.real * max(ctx["nd"], 1))()
        if ctx["closed"]:
            dep = ctx["dep_index"]
            asm = [float(a.rstrip("f")) for a in ctx["assembly"]]
            for i, t in enumerate(dep):
                self._qp[i] = asm[t]

    def _arr(self, v, n):
        a = np.ascontiguousarray(np.asarray(v, dtype=self.np_real).reshape(n))
        return a, a.ctypes.data_as(ctypes.POINTER(self.real))

    def _out(self, n):
        a = np.zeros(n, dtype=self.np_real)
        return a, a.ctypes.data_as(ctypes.POINTER(self.real))

    def default_params(self) -> None:
        """Reset ``params`` to the generated defaults (``NAME_default_params``)."""
        self._fn["default_params"](ctypes.byref(self.params))

    def init(self) -> int:
        """Call ``PREFIX_init``: the state from ``params`` (theta_hat = theta0, VE at rest).

        Returns
        -------
        int
            0, or the code of the first invalid params field (:meth:`param_name` names it).
        """
        return self._fn["init"](ctypes.byref(self.state), ctypes.byref(self.params))

    def check_params(self) -> int:
        """``PREFIX_check_params`` of ``params``: 0, or the code (1 + struct index) of the first invalid field."""
        return self._fn["check_params"](ctypes.byref(self.params))

    def param_name(self, code: int) -> str:
        """The params field of a :meth:`check_params` code (``""`` for any other value)."""
        return self._fn["param_name"](ctypes.c_int(code)).decode()

    def step(self, q: ArrayLike, qd: ArrayLike, fh: ArrayLike) -> tuple[int, np.ndarray]:
        """One step with the built-in VE: returns (rc, tau)."""
        _, pq = self._arr(q, self.nq)
        _, pqd = self._arr(qd, self.nq)
        _, pf = self._arr(fh, self.nx)
        tau, pt = self._out(self.nq)
        rc = self._fn["step"](ctypes.byref(self.state), ctypes.byref(self.params), pq, pqd, pf, pt)
        return rc, tau.astype(float)

    def control(self, q: ArrayLike, qd: ArrayLike, fh: ArrayLike, ve: ArrayLike) -> tuple[int, np.ndarray]:
        """Controller only (ve: admittance [x_e, xd_e, xdd_e], impedance/coupler f_e)."""
        _, pq = self._arr(q, self.nq)
        _, pqd = self._arr(qd, self.nq)
        _, pf = self._arr(fh, self.nx)
        vv = np.asarray(ve, dtype=float).ravel()
        _, pv = self._arr(vv, vv.size)
        tau, pt = self._out(self.nq)
        rc = self._fn["control"](ctypes.byref(self.state), ctypes.byref(self.params), pq, pqd, pf, pv, pt)
        return rc, tau.astype(float)

    def kinematics(self, q: ArrayLike) -> tuple[int, np.ndarray, np.ndarray]:
        """``(x, J)`` of ``PREFIX_kinematics`` at the independent coordinates ``q``."""
        _, pq = self._arr(q, self.nq)
        x, px = self._out(self.nx)
        J, pJ = self._out(self.nx * self.nq)
        rc = self._fn["kinematics"](pq, self._qp, px, pJ)
        return rc, x.astype(float), J.reshape(self.nx, self.nq).astype(float)

    def motors(self, q: ArrayLike, qd: ArrayLike) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """``(rc, qa, qda, Ja)`` of ``PREFIX_motors`` at the coordinates (devices whose motors are other joints)."""
        fn = getattr(self.lib, f"{self.ctx['prefix']}_motors")
        fn.restype = ctypes.c_int
        _, pq = self._arr(q, self.nq)
        _, pqd = self._arr(qd, self.nq)
        qa, pa = self._out(self.nq)
        qda, pda = self._out(self.nq)
        Ja, pJ = self._out(self.nq * self.nq)
        rc = fn(pq, pqd, self._qp, pa, pda, pJ)
        return rc, qa.astype(float), qda.astype(float), Ja.reshape(self.nq, self.nq).astype(float)

    def regressor(self, q: ArrayLike, qd: ArrayLike, xdr: ArrayLike, xddr: ArrayLike) -> tuple[int, np.ndarray]:
        """``Y_r(q, qd, xd_r, xdd_r)`` of ``PREFIX_regressor``, shape (nx, p)."""
        _, pq = self._arr(q, self.nq)
        _, pqd = self._arr(qd, self.nq)
        _, p1 = self._arr(xdr, self.nx)
        _, p2 = self._arr(xddr, self.nx)
        Y, pY = self._out(self.nx * self.np)
        rc = self._fn["regressor"](pq, pqd, p1, p2, self._qp, pY)
        return rc, Y.reshape(self.nx, self.np).astype(float)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, fext: ArrayLike,
                         theta: ArrayLike | None = None) -> tuple[int, np.ndarray]:
        """Plant model: (rc, qdd); ``theta`` (length NTHETA, physical parameters) defaults to nominal."""
        _, pq = self._arr(q, self.nq)
        _, pqd = self._arr(qd, self.nq)
        _, pt = self._arr(tau, self.nq)
        _, pf = self._arr(fext, self.nx)
        qdd, pa = self._out(self.nq)
        if theta is None:
            rc = self._fn["forward_dynamics"](pq, pqd, pt, pf, self._qp, pa)
        else:
            _, pth = self._arr(theta, self.ctx["nth"])
            rc = self._fn["forward_dynamics_theta"](pq, pqd, pt, pf, pth, self._qp, pa)
        return rc, qdd.astype(float)

    def velocity_estimator(self) -> ctypes.Structure:
        """A fresh ``NAME_velocity`` struct (ctypes) for :meth:`velocity_update`."""
        V = type("Velocity", (ctypes.Structure,), {"_fields_": [("q_prev", self.real * self.nq),
                                                                ("qd", self.real * self.nq),
                                                                ("initialized", ctypes.c_int)]})
        v = V()
        self._fn["velocity_init"](ctypes.byref(v))
        return v

    def velocity_update(self, v: ctypes.Structure, T: float, wc: float, q: ArrayLike) -> tuple[int, np.ndarray]:
        """Backward difference + exact first-order low-pass: returns (rc, qd)."""
        _, pq = self._arr(q, self.nq)
        qd, pqd = self._out(self.nq)
        rc = self._fn["velocity_update"](ctypes.byref(v), self.real(T), self.real(wc), pq, pqd)
        return rc, qd.astype(float)

    def get(self, struct: ctypes.Structure, name: str) -> float | np.ndarray:
        """Field ``name`` of a ctypes struct as a float or a numpy array."""
        v = getattr(struct, name)
        return np.array(v[:], dtype=float) if hasattr(v, "__len__") else v


def build(files: dict, ctx: dict, out_dir: str | None = None, extra_flags: list | None = None,
          extra_sources: list | None = None) -> Controller:
    """Write (to ``out_dir`` or a temporary directory), compile and load a generated controller.

    ``extra_sources``: names in ``files`` compiled into the same library (e.g. the simulator driver).
    Without ``out_dir`` the temporary directory is removed once the library is loaded (the loaded
    library stays mapped), also when compiling or loading fails; ``Controller.workdir`` is then None.
    """
    if out_dir is not None:
        return _build_in(files, ctx, out_dir, extra_flags, extra_sources)
    with tempfile.TemporaryDirectory(prefix="hapticgen-build-") as tmp:
        ctrl = _build_in(files, ctx, tmp, extra_flags, extra_sources)
    ctrl.workdir = None
    return ctrl


def _build_in(files: dict, ctx: dict, workdir: str, extra_flags: list | None,
              extra_sources: list | None) -> Controller:
    """Write, compile and load in ``workdir`` (see :func:`build`)."""
    write_files(files, workdir)
    srcs = [os.path.join(workdir, f"{ctx['prefix']}.c")] + [os.path.join(workdir, f) for f in (extra_sources or [])]
    lib = compile_shared(srcs, os.path.join(workdir, f"lib{ctx['prefix']}.so"), extra_flags, include=workdir)
    return Controller(lib, ctx, workdir)
