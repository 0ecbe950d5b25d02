"""Lightning callbacks: StageSwitch, MeshExport, Evaluate, image logging."""
