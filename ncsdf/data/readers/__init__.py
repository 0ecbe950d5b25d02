"""Readers, one per on-disk format; each returns a validated Scene and raises SceneError naming the file.

monosdf.read_monosdf (cameras.npz + *_rgb.png + *_normal.npy), sdfstudio.read_sdfstudio (meta_data.json),
icl.read_icl (ICL-NUIM living room); each has a writer (write_*) used for fixtures and conversion.
"""
