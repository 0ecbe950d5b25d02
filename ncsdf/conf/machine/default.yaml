# Process-wide settings of the machine a run is on (ncsdf/train.py apply_machine_settings); none changes a value.
threads: auto            # torch threads per job: auto = cores / n_jobs under hydra/launcher=parallel, else all cores
flush_denormals: true    # CPU: subnormal floats as zero (a trained model steps 1.2-1.4x faster; ncsdf/utils/numerics.py)
keep_freed_memory: true  # CPU (glibc): malloc keeps freed memory for reuse, no page faults on large tensors (ncsdf/utils/memory.py)
