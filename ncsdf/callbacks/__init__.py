"""Lightning callbacks: MeshExport (marching cubes, then the run's evaluation) and TexturePreview."""
