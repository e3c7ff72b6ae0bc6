"""Write `frey_law_avin_2010_endurance.csv`: the Frey-Law & Avin (2010) endurance-time power
curves ET = b0 · f^b1 (ET in s, f the fraction of MVC) for the shoulder and the elbow, sampled
at f = 0.1, 0.2, …, 0.9.

The coefficients are Table 2 of L. A. Frey-Law and K. G. Avin, *Endurance time is joint-specific:
a modelling and meta-analysis investigation*, Ergonomics 53(1):109-129, 2010,
doi:10.1080/00140130903389068 (fitted there to 369 endurance times from 194 studies), as
transcribed in `shared/spec/LITERATURE.md` (tag S2: two independent transcriptions agree).
The rows are therefore the published regression curves, not individual measurements.

Run from the repository root: `python data/make_frey_law_avin_2010.py`.
"""

import csv
from pathlib import Path

COEFFICIENTS = {"shoulder": (14.86, -1.83), "elbow": (17.98, -2.21)}  # (b0 s, b1)
LOADS = [round(0.1 * i, 1) for i in range(1, 10)]
SUBJECT = "frey_law_avin_2010"


def main() -> Path:
    out = Path(__file__).with_name("frey_law_avin_2010_endurance.csv")
    with out.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["subject", "joint", "relative_load", "endurance_time_s"])
        for joint, (b0, b1) in COEFFICIENTS.items():
            for load in LOADS:
                w.writerow([SUBJECT, joint, load, f"{b0 * load**b1:.6g}"])
    return out


if __name__ == "__main__":
    print(f"wrote {main()}")
