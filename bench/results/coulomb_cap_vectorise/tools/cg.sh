# callgrind of the timed steps only (issue 34): BIN TAG
bin=$1 tag=$2
for law in hertz linear; do
  valgrind --tool=callgrind --instr-atstart=no --collect-atstart=no \
    --callgrind-out-file=/tmp/cg/cg.$tag.$law.out $bin $law 2000 200 200 > /tmp/cg/cg.$tag.$law.log 2>&1
  echo "$tag $law rc=$?"
done
