"""Entry point in a checkout: `python launch.py [overrides]`, the same command as the installed `ncsdf-train`
(ncsdf/launch.py: Hydra composes ncsdf/conf/ and ncsdf.train.run trains it)."""

from ncsdf.launch import main

if __name__ == "__main__":
    main()
