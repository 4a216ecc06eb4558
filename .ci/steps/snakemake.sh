#!/usr/bin/env bash
# Issue 13 (beyond one machine): a study run through Snakemake
# (examples/snakemake/Snakefile: `rhinomorph map prepare` per subject, then
# `rhinomorph reduce average|csa|export|shape|report`) on a small synthetic
# cohort (6 phantom subjects in 2 groups, 2 mm slices, λ list [1, 10]) must
# equal a plain `rhinomorph run` of the same study in another folder: every
# file under tables/, figures/, meshes/ and stacks/ byte for byte, and
# run.json but for what differs between any two runs (command, per-stage
# timings and cache use, thread count; index.html shows these too, so it
# is not compared). Then `rhinomorph run` into the Snakemake folder must
# compute nothing. Prints the time of each part.
set -euo pipefail
t0=$(date +%s)
lap() { echo "--- $1: $(( $(date +%s) - t0 )) s"; }
bin=$PWD/target/release/rhinomorph
work=target/ci-snakemake
venv=target/ci-snakemake-venv
[ -x "$venv/bin/snakemake" ] || { python3 -m venv "$venv" && "$venv/bin/pip" install -q --no-cache-dir snakemake; }
"$venv/bin/snakemake" --version
lap "pip (snakemake)"
rm -rf "$work"
mkdir -p "$work"
"$bin" -q phantom --groups "A:3,B:3:septal_deviation_mm=+3" --seed 13 --out "$work/data"
# The group only (the generator's other columns, e.g. ams_choana_mm, are
# ground truth, not covariates).
cut -d, -f1,2 "$work/data/groups.csv" > "$work/data/group.csv"
{
  cat <<'TOML'
name = "snakemake-ci"
seed = 13
groups = "data/group.csv"
[input]
kind = "labels"
labels = [3, 4, 5]
[register]
lambda = 10.0
lambdas = [1.0, 10.0]
[slice]
spacing_mm = 2.0
[surface]
field_step = 2
TOML
  for i in 1 2 3 4 5 6; do printf '[[subjects]]\nfile = "data/S%03d_seg.nrrd"\n' "$i"; done
} > "$work/study.toml"
test "$("$bin" map --list-subjects "$work/study.toml" | wc -l)" = 6
lap "phantom cohort (6 subjects)"
"$venv/bin/snakemake" -s examples/snakemake/Snakefile --cores 2 --quiet rules \
  --directory "$work" --config study=study.toml out=smk rhinomorph="$bin"
lap "snakemake --cores 2 (map ×6, reduce ×5)"
"$bin" run "$work/study.toml" --out "$work/plain" 2> "$work/plain.log"
lap "rhinomorph run (another folder)"
"$bin" run "$work/study.toml" --out "$work/smk" 2> "$work/rerun.log"
cat "$work/rerun.log"
grep -q "prepare: 6 subjects: 6 cached, 0 computed" "$work/rerun.log" \
  || { echo "run after Snakemake recomputed subjects"; exit 1; }
for s in average csa export shape; do
  grep -q "^$s: cached;" "$work/rerun.log" || { echo "run after Snakemake recomputed $s"; exit 1; }
done
lap "rhinomorph run into the Snakemake folder (all cached)"
"$venv/bin/python" - "$work/smk" "$work/plain" <<'PY'
import hashlib, json, pathlib, sys
a, b = map(pathlib.Path, sys.argv[1:3])
def files(root):
    return {p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for d in ("tables", "figures", "meshes", "stacks") for p in (root / d).rglob("*") if p.is_file()}
fa, fb = files(a), files(b)
bad = sorted(k for k in fa.keys() | fb.keys() if fa.get(k) != fb.get(k))
tables = sum(k.startswith("tables/") for k in fb)
print(f"{len(fb)} files compared ({tables} under tables/), {len(bad)} differ")
for k in bad:
    print("  differs:", k, "(missing on one side)" if k not in fa or k not in fb else "")
def record(root):
    r = json.loads((root / "run.json").read_text())
    for k in ("command", "timings", "threads", "stages"):
        r.pop(k)
    return r
same_json = record(a) == record(b)
print("run.json (without command, timings, threads, stages):", "same" if same_json else "DIFFERS")
sys.exit(0 if not bad and same_json and tables > 0 else 1)
PY
lap "comparison"
