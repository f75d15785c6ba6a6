# dbc_decode.awk - decode candump -L lines with a DBC file (busybox awk).
#
#   awk -v SIG='regex' -f dbc_decode.awk board/wtp.dbc capture.log
#
# First file: the DBC (BO_, SG_ and VAL_ lines). Second: candump -L lines
# "(SEC.USEC) IF ID#HEX". For every frame of a message that has a signal
# whose lower-case name matches SIG, prints "TIME NAME VALUE [LABEL]" with
# VALUE = raw * factor + offset and LABEL from the VAL_ table when there is
# one. Intel (@1) and Motorola (@0) byte order, signed (-) and unsigned (+),
# signals up to 32 bits. `-v IDS=1` instead prints every message of the DBC:
# "ID_HEX NAME TRANSMITTER" per BO_ line.
function hexval(h,   i, c, v) {
  v = 0; h = toupper(h)
  for (i = 1; i <= length(h); i++) { c = index("0123456789ABCDEF", substr(h, i, 1)) - 1; v = v * 16 + c }
  return v
}
function pow2(n,   r) { r = 1; while (n-- > 0) r *= 2; return r }
function bit(bytes, pos,   b) {
  b = int(pos / 8)
  return and(rshift(bytes[b], pos % 8), 1)
}
FNR == NR {
  if ($1 == "BO_") {
    cur = $2 + 0; name = $3; sub(":", "", name)
    msgname[cur] = name; msgtx[cur] = $5
  } else if ($1 == "SG_" && cur != "") {
    line = $0
    sub(/^[ \t]*SG_[ \t]+/, "", line)
    split(line, parts, ":")
    split(parts[1], nm, " "); sname = nm[1]
    spec = parts[2]
    match(spec, /[0-9]+\|[0-9]+@[01][+-]/)
    s = substr(spec, RSTART, RLENGTH)
    split(s, a, /[|@]/)
    factor = 1; offset = 0
    if (match(spec, /\([^)]*\)/)) {
      fo = substr(spec, RSTART + 1, RLENGTH - 2); split(fo, f, ",")
      factor = f[1] + 0; offset = f[2] + 0
    }
    n = ++nsig[cur]
    sig_name[cur, n] = sname; sig_start[cur, n] = a[1] + 0; sig_len[cur, n] = a[2] + 0
    sig_order[cur, n] = substr(a[3], 1, 1); sig_signed[cur, n] = (substr(a[3], 2, 1) == "-")
    sig_factor[cur, n] = factor; sig_offset[cur, n] = offset
  } else if ($1 == "VAL_") {
    vid = $2 + 0; vs = $3
    rest = $0; sub(/^[ \t]*VAL_[ \t]+[0-9]+[ \t]+[^ \t]+[ \t]+/, "", rest)
    while (match(rest, /-?[0-9]+[ \t]+"[^"]*"/)) {
      pair = substr(rest, RSTART, RLENGTH); rest = substr(rest, RSTART + RLENGTH)
      k = pair; sub(/[ \t].*/, "", k)
      lbl = pair; sub(/^[^"]*"/, "", lbl); sub(/"$/, "", lbl)
      label[vid, vs, k + 0] = lbl
    }
  }
  next
}
IDS == 1 { next }
{
  # (1700000000.123456) vcan0 181#0011223344556677
  t = $1; gsub(/[()]/, "", t)
  split($3, fr, "#")
  id = hexval(fr[1]); if (length(fr[1]) > 3) id += 2147483648
  if (!(id in nsig)) next
  data = fr[2]
  for (i = 0; i < 8; i++) bytes[i] = (2 * i < length(data)) ? hexval(substr(data, 2 * i + 1, 2)) : 0
  for (n = 1; n <= nsig[id]; n++) {
    if (tolower(sig_name[id, n]) !~ SIG) continue
    len = sig_len[id, n]; pos = sig_start[id, n]; raw = 0
    if (sig_order[id, n] == "1") {
      for (i = len - 1; i >= 0; i--) raw = raw * 2 + bit(bytes, pos + i)
    } else {
      for (i = 0; i < len; i++) {
        raw = raw * 2 + bit(bytes, pos)
        if (pos % 8 == 0) pos += 15; else pos--
      }
    }
    if (sig_signed[id, n] && raw >= pow2(len - 1)) raw -= pow2(len)
    val = raw * sig_factor[id, n] + sig_offset[id, n]
    lb = ((id, sig_name[id, n], raw) in label) ? " " label[id, sig_name[id, n], raw] : ""
    printf "%s %s %s%s\n", t, sig_name[id, n], val, lb
  }
}
END {
  if (IDS == 1)
    for (m in msgname) printf "%X %s %s\n", (m + 0 >= 2147483648 ? m - 2147483648 : m + 0), msgname[m], msgtx[m]
}
