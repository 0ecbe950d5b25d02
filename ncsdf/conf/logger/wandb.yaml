# Offline unless logged in (WANDB_API_KEY or `wandb login`); WANDB_MODE overrides.
# Sync an offline run later: wandb sync <run dir>/wandb/offline-run-*
wandb:
  _target_: ncsdf.loggers.wandb_logger
  project: ncsdf
  name: null
  group: null
  tags: null
  mode: auto
