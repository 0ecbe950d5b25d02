# TensorBoard is an optional extra: pip install 'ncsdf[tensorboard]' (without it this logger stops with that hint).
tensorboard:
  _target_: ncsdf.loggers.tensorboard_logger
  name: tensorboard
