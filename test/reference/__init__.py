"""The reference implementations the parity tests compare the production kernels with."""
