"""
The scalar kernels: the one physics of the package.

``simulate()``, the streaming ``Simulator``, the input gate (node and replay), the dead
reckoner and the ensembles all run these functions, compiled by numba where it is installed
and as plain Python where it is not (:mod:`gyro_platform.jit`).  One file per role:

* :mod:`.slots` - tables of named slots (a vector's layout declared once);
* :mod:`.error_registry` - the instrument-error sources, each declared once;
* :mod:`.layout` - the slot tables of the kernels' vectors and the named codes;
* :mod:`.face` - what the rest of the package reads and builds the vectors with: a
  simulator's state (:func:`.face.new_state`), fields by physical name;
* :mod:`.quaternion` - scalar Hamilton algebra;
* :mod:`.kinematics` - the Earth, the reference trihedra, the base-motion interpolant;
* :mod:`.equations` - C(4.10)/(4.11) with χ of C(4.6), the constraints, C(2.1)-(2.2);
* :mod:`.step` - the RK4 sample step;
* :mod:`.drift` - the instrument errors' terms and their random numbers;
* :mod:`.batch` - the batch, dead-reckoning and ensemble loops;
* :mod:`.gate_machine` - the input gate's compiled state machine.
"""
