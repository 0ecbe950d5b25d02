# @package _global_
# NeuRIS's adaptive normal prior (Wang et al., ECCV 2022; code: jiepengwang/NeuRIS, confs/neuris.conf,
# models/dataset.py score_pixels_ncc, exp_runner.py patch_match): the prior is used on a pixel only where a
# 7x7 patch (2 px apart), warped into the 6 neighbouring images (by index) through the plane of the rendered
# depth and the prior normal, agrees (NCC > 0.34) with at least 3 of them; from 37.5% of the run (6e4 of 1.6e5
# steps). Details and what is not mirrored: ncsdf/systems/prior_filter.py.
system:
  prior_filter:
    _target_: ncsdf.systems.prior_filter.NeurisPriorFilter
    patch_size: 7
    patch_step: 2.0
    ncc_threshold: 0.34
    num_neighbours: 6
    min_agreeing: 3
    start_fraction: 0.375
    cov_floor: 10.0
    cov_offset: 20.0
    keep_without_evidence: false
