# Fails the first time it sees a batch, then works: a marker file per batch in directory $1,
# named by the checksum of the batch's input.
input=$(cat)
key=$(printf '%s\n' "$input" | cksum | cut -d' ' -f1)
if [ ! -e "$1/$key" ]; then
    : > "$1/$key"
    echo "first try of this batch fails on purpose" >&2
    exit 1
fi
printf '%s\n' "$input" | awk -f tests/blackbox/linear.awk
