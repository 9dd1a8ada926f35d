# y = x1 + 2 x2, but NaN where x1 > 2 (a run that failed inside the model).
BEGIN { FS = "," }
NR == 1 { print "y"; next }
NF > 0 { if ($1 > 2) print "nan"; else printf "%.17g\n", $1 + 2 * $2 }
