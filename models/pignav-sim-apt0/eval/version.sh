#!/usr/bin/env bash
# An earlier bundled version of pignav-sim-apt0, taken from git into runs/pignav-sim-apt0-vN (config.json +
# model.safetensors, sha256 checked), for the scripts that start from it: models/pignav-sim-apt0 holds only the
# current version, so a script that says "--init pignav-sim-apt0" means whichever version is bundled when it runs.
# Usage: bash models/pignav-sim-apt0/eval/version.sh 4|5|6    (prints the folder; needs a git checkout with history)
set -euo pipefail
N=${1:?usage: version.sh 4|5|6}
case $N in
  4) C=609726d; SHA=5be672b2c72bcecc585dbdc9ab0a13705146c880a72cd859107f6a865fb50b1f ;;
  5) C=e787462; SHA=786de9c243af42bb781549b805c24731ae88e2b6e06ab3105650c0aa7eb50c2a ;;
  6) C=f65a860; SHA=edd3cb3192038ced81d4e598b5e2ade9a4d50cd8083d7c18e7d10b62f29e29f1 ;;
  *) echo "version.sh: no bundled version $N recorded here (4, 5 or 6)" >&2; exit 2 ;;
esac
D=runs/pignav-sim-apt0-v$N
if [ ! -f "$D/model.safetensors" ] || [ "$(sha256sum < "$D/model.safetensors" | cut -d' ' -f1)" != "$SHA" ]; then
  git cat-file -e "$C" 2>/dev/null || { echo "version.sh: commit $C is not in this checkout (a shallow clone?): \
git fetch --unshallow, or copy version $N's files into $D" >&2; exit 1; }
  mkdir -p "$D"
  git show "$C:models/pignav-sim-apt0/config.json" > "$D/config.json"
  git show "$C:models/pignav-sim-apt0/model.safetensors" > "$D/model.safetensors"
  [ "$(sha256sum < "$D/model.safetensors" | cut -d' ' -f1)" = "$SHA" ] || { echo "version.sh: sha256 mismatch" >&2; exit 1; }
fi
echo "$D"
