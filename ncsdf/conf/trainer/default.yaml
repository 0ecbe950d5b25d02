# One process on one device (`accelerator: auto` picks a GPU when there is one). Lightning Trainer arguments.
accelerator: auto
devices: 1
precision: 32-true
log_every_n_steps: 10
enable_progress_bar: true
