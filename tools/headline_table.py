"""The README's speed table from `hitscan bench --json` files: per scene and thread count, the
default structure's MRays/s, the fastest peer's and their ratio for each ray kind, with each
kind's share of rays that enter the scene's box and that hit.

    python tools/headline_table.py docs/results/headline_*.json [--structure bvh8]
"""
import argparse
import json
from pathlib import Path

PEER_NAMES = {"embree3": "Embree 3", "tinybvh": "tinybvh", "mitsuba": "Mitsuba 3",
              "embree": "Embree 4 (embreex)"}


def peer_label(name: str) -> str:
    """'embree3.high.packet16' -> 'Embree 3 high packet16'."""
    head, *rest = name.split(".")
    head = PEER_NAMES.get(head, head)
    return " ".join([head, *[r.replace("_", " ") for r in rest]])


def rows(result: dict, structure: str):
    kinds = result["kinds"]
    shares = result["ray_shares"]
    scene = Path(result["scene"]).stem.replace("_", " ")
    title = f"{scene} ({result['triangles'] // 1000}k, {result['camera']['viewpoint']})"
    yield [title, "rays in the root box / that hit", ""] + [
        f"{shares[k]['in_root_box']:.0%} / {shares[k]['hit']:.0%}" for k in kinds]
    for threads, best in result["fastest_peer"].items():
        ours = next(r for r in result["results"]
                    if r["structure"] == structure and str(r["threads"]) == threads)
        cells = []
        for k in kinds:
            b = best[k]
            cells.append(f"{ours['mrays'][k]:.3g} / {b['mrays']:.3g} = **{ours['mrays'][k] / b['mrays']:.2f}** "
                         f"({peer_label(b['peer'])})")
        yield [title, f"{structure} / fastest peer", threads] + cells


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+")
    ap.add_argument("--structure", default="bvh8")
    args = ap.parse_args()
    results = [json.loads(Path(f).read_text()) for f in args.files]
    kinds = results[0]["kinds"]
    print("| scene | row | threads | " + " | ".join(kinds) + " |")
    print("|---" * (3 + len(kinds)) + "|")
    for result in results:
        for row in rows(result, args.structure):
            print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
