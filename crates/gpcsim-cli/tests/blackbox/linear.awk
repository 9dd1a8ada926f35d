# y = x1 + 2 x2 and z = x1 x2 for gpcsim's tests (any number of input columns; uses the first two).
BEGIN { FS = "," }
NR == 1 { print "y,z"; next }
NF > 0 { printf "%.17g,%.17g\n", $1 + 2 * $2, $1 * $2 }
