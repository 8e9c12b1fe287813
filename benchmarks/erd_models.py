"""Load every URDF of the installed example-robot-data and tally what ftsmc accepts and why it
refuses the rest (the README's figures on model checks).

    python benchmarks/erd_models.py
"""

import collections
import glob

import ftsmc

KINDS = (
    ("mimic", "mimic joints"),
    ("triangle", "impossible inertia"),
    ("semi-definite", "impossible inertia"),
    ("needs a mass", "impossible inertia"),
    ("no actuated joint", "no joint"),
    ("singular", "singular mass matrix"),
)


def main() -> None:
    share = ftsmc.robots._erd_share()
    files = sorted(glob.glob(str(share / "example-robot-data/robots/**/*.urdf"), recursive=True))
    tally: collections.Counter = collections.Counter()
    for path in files:
        try:
            ftsmc.load_robot(path)
            tally["loads"] += 1
        except ftsmc.FtsmcError as exc:
            kind = next((k for key, k in KINDS if key in str(exc)), "other")
            tally[kind] += 1
            print(f"refused {path.split('robots/')[-1]}: {str(exc).split(': ', 1)[-1][:160]}")
    print(f"{len(files)} URDF files: " + ", ".join(f"{k} {v}" for k, v in tally.most_common()))


if __name__ == "__main__":
    main()
