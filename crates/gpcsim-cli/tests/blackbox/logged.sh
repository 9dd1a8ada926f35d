# Appends the batch's input rows to the log file $1, waits $2 seconds, then evaluates
# tests/blackbox/linear.awk: the log counts which rows were run, and how often.
input=$(cat)
printf '%s\n' "$input" | tail -n +2 >> "$1"
sleep "$2"
printf '%s\n' "$input" | awk -f tests/blackbox/linear.awk
