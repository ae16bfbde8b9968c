"""The paper's statistics on a repeated-measures table: ART ANOVA and Holm-corrected Wilcoxon.

Run: python examples/art_anova.py
"""

import numpy as np
import pandas as pd

from soie.analysis import art_anova, paired_wilcoxon

# A made-up 2 x 2 x 2 within-subject design with 12 participants (seeded).
rng = np.random.default_rng(0)
rows = []
for subject in range(12):
    offset = rng.normal(0, 0.3)
    for human in ("sharp", "noisy"):
        for robot in ("sharp", "noisy"):
            for controller in ("SOIE", "HIC"):
                effect = 0.5 * (human == "noisy") + 0.8 * (robot == "noisy") * (controller == "HIC")
                rows.append(
                    dict(
                        participant=subject,
                        human_noise=human,
                        robot_noise=robot,
                        controller=controller,
                        J_h=offset + effect + rng.normal(0, 0.2),
                    )
                )
df = pd.DataFrame(rows)
table = art_anova(
    df,
    "J_h",
    within=("human_noise", "robot_noise", "controller"),
    subject="participant",
    strata="separate",
)
print(table[["term", "F", "df1", "df2", "p_val"]].round(4).to_string(index=False))
print(paired_wilcoxon(df, "J_h", "controller", "participant", by=("robot_noise",)))
