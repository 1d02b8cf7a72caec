"""Code generation: the printer, the device functions, the template context and rendering.

:mod:`~hapticgen.codegen.printer` (sympy -> C statements after CSE, :class:`PrintedBlock`) ->
:mod:`~hapticgen.codegen.device_functions` (the device's kinematics, regressor, control law and plant
as printed blocks) -> :mod:`~hapticgen.codegen.context` (the plain template context) ->
:mod:`~hapticgen.codegen.render` (the templates; no disk I/O).  The fixed C that every controller
shares lives in ``runtime/``.
"""
