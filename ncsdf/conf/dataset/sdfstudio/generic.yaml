# Any scene in sdfstudio format: python launch.py dataset=sdfstudio/generic dataset.root=/path/to/scene
# Optional GT in the frame `worldtogt` maps to: dataset.gt_mesh=/path/to/gt.ply (then eval=visibility).
_target_: ncsdf.data.modules.sdfstudio.SDFStudioDataModule
root: ???
gt_mesh: null
name: null
val_views: 2
