#!/usr/bin/env bash
# Issue 11: the demo's groups (B: septal deviation +3 mm) must show as a
# significant shape effect: `shape ~ group` in target/ci-demo/tables/anova.csv
# (written by the demo step, 999 permutations) has p < 0.01.
set -euo pipefail
f=target/ci-demo/tables/anova.csv
test -s "$f" || { echo "$f missing (demo step)"; exit 1; }
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) c[$i] = i; next }
  $c["term"] == "group" { found = 1
    printf "demo shape ~ group: Rsq %.3f, F %.2f, Z %.2f, p %s\n", $c["rsq"], $c["f"], $c["z"], $c["p"]
    if ($c["p"] + 0 >= 0.01) { print "the demo group effect is not significant (p >= 0.01)"; exit 1 } }
  END { if (!found) { print "no `group` row in " FILENAME; exit 1 } }' "$f"
