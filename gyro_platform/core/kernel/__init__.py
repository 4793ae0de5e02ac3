"""
The scalar kernels: the one physics of the package.

``simulate()``, the streaming ``Simulator``, the input gate (node and replay), the dead
reckoner and the ensembles all run these functions, compiled by numba where it is installed
and as plain Python where it is not (:mod:`.jit`).  One file per role:

* :mod:`.layout` - the data layout and the named codes;
* :mod:`.quaternion` - scalar Hamilton algebra;
* :mod:`.kinematics` - the Earth, the reference trihedra, the base-motion interpolant;
* :mod:`.equations` - C(4.10)/(4.11) with χ of C(4.6), the constraints, C(2.1)-(2.2);
* :mod:`.step` - the RK4 sample step;
* :mod:`.batch` - the batch, dead-reckoning and ensemble loops.
"""
