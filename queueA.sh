#!/bin/bash
cd /work/scratch25
for spec in "0.004 1.0 1" "0.008 1.0 1" "0.001 1.0 1" "0.002 1.0 2" "0.002 1.0 3" "0.002 0.5 1"; do
  set -- $spec
  nice /work/venv/bin/python rough.py "[128, 8]" $1 $2 $3 > f128_a${1}_L${2}_s${3}.log 2>&1
done
