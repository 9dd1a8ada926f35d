# The Ishigami function as a black box for `gpcsim uq` (a = 7, b = 0.1):
#   gpcsim uq models/ishigami-inputs.toml --command "awk -f models/ishigami.awk" --samples 200
# stdin: a header (x1,x2,x3), then one row per point; stdout: a header (y), one row per point.
BEGIN { FS = ","; a = 7; b = 0.1 }
NR == 1 { print "y"; next }
NF > 0 {
    x1 = $1; x2 = $2; x3 = $3
    printf "%.17g\n", sin(x1) + a * sin(x2)^2 + b * x3^4 * sin(x1)
}
