#!/usr/bin/env bash
# Builds the boot image of the wtp box for a Debian PREEMPT_RT kernel.
#
#   bash scripts/build-image.sh [BUILD_DIR]       (make image: BUILD_DIR=build)
#
# Output in BUILD_DIR/image/:
#   vmlinuz              Debian's linux-image-*-rt-amd64 kernel
#   initramfs.cpio.gz    the box: busybox, board/init, modules (board/modules.txt
#                        plus their dependencies from modules.dep), iproute2 ip,
#                        can-utils candump/cansend, comedi_config, /etc/wtp/*,
#                        and the statically linked wtp when it has been built
#   test-overlay.cpio.gz the target test (tests/target/): guest test script,
#                        static helpers, cyclictest, c4g_sim when built; the
#                        kernel unpacks it over the box when concatenated
#   cmdline.txt          board/cmdline.txt
#   manifest.txt         what went in
# The kernel .deb is fetched with `apt-get download` (never installed on the
# host) and cached with its extraction in BUILD_DIR/image/cache/.
# Host packages: qemu-system-x86 busybox-static kmod cpio xz-utils zstd
# (install-deps.sh group "image") plus the base set (can-utils, rt-tests,
# libcomedi-dev, iproute2, gcc).
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
BUILD=${1:-build}
[[ "$BUILD" = /* ]] || BUILD="$ROOT/$BUILD"
OUT="$BUILD/image"
CACHE="$OUT/cache"
STAGE="$OUT/stage"
KPKG_META=${KPKG_META:-linux-image-rt-amd64}

say() { echo "build-image: $*"; }
die() { echo "build-image: ERROR: $*" >&2; exit 1; }

for tool in dpkg-deb depmod cpio gzip gcc strip busybox; do
  command -v "$tool" >/dev/null || die "missing host tool '$tool' (bash scripts/install-deps.sh image)"
done
mkdir -p "$CACHE"

# ---- 1. kernel package ---------------------------------------------------------
# The meta package depends on exactly one versioned linux-image-*-rt-amd64.
KPKG=$(apt-cache depends "$KPKG_META" 2>/dev/null | awk '/Depends: linux-image-[0-9].*-rt-amd64/ {print $2; exit}' || true)
if [[ -z "$KPKG" ]]; then
  # Offline or no apt lists: fall back to the newest cached package.
  deb=$(ls -1t "$CACHE"/linux-image-*-rt-amd64_*.deb 2>/dev/null | head -1 || true)
  [[ -n "$deb" ]] || die "cannot resolve $KPKG_META (run apt-get update) and nothing cached in $CACHE"
  KPKG=$(dpkg-deb -f "$deb" Package)
  say "apt-cache could not resolve $KPKG_META; using cached $KPKG"
fi
deb=$(ls -1 "$CACHE/${KPKG}"_*.deb 2>/dev/null | head -1 || true)
if [[ -z "$deb" ]]; then
  say "downloading $KPKG (apt-get download)"
  (cd "$CACHE" && apt-get download "$KPKG" 2>&1 | grep -v '^W: Download is performed unsandboxed' || true)
  deb=$(ls -1 "$CACHE/${KPKG}"_*.deb 2>/dev/null | head -1 || true)
  [[ -n "$deb" ]] || die "apt-get download $KPKG failed"
fi
KDEB_VER=$(dpkg-deb -f "$deb" Version)
KX="$CACHE/$KPKG-$KDEB_VER"
if [[ ! -f "$KX/.extracted" ]]; then
  say "extracting $(basename "$deb")"
  rm -rf "$KX"; mkdir -p "$KX"
  dpkg-deb -x "$deb" "$KX"
  touch "$KX/.extracted"
fi
KVER=$(ls -1 "$KX/lib/modules" | head -1)
[[ -n "$KVER" && -f "$KX/boot/vmlinuz-$KVER" ]] || die "no kernel in $deb"
KMOD="$KX/lib/modules/$KVER"
# The .deb ships no modules.dep (its postinst runs depmod): make it here.
[[ -f "$KMOD/modules.dep" ]] || depmod -b "$KX" "$KVER"
grep -q '^CONFIG_PREEMPT_RT=y' "$KX/boot/config-$KVER" || die "$KPKG is not a PREEMPT_RT kernel"
say "kernel $KVER ($KPKG $KDEB_VER)"

# ---- 2. staging tree of the box -------------------------------------------------
rm -rf "$STAGE"
BOX="$STAGE/box"; TST="$STAGE/test"
mkdir -p "$BOX"/{bin,sbin,usr/bin,usr/sbin,lib,lib64,etc/wtp,proc,sys,dev,run,tmp,root,var/log,var/run,mnt}
mkdir -p "$TST/test/bin"
MANIFEST="$OUT/manifest.txt"
: > "$MANIFEST"
note() { echo "$*" >> "$MANIFEST"; }

# busybox-static and its applet links
BB=$(command -v busybox)
readelf -d "$BB" 2>/dev/null | grep -q NEEDED && die "$BB is not static (install busybox-static)"
install -m 0755 "$BB" "$BOX/bin/busybox"
while read -r applet; do
  [[ "$applet" == bin/busybox || -z "$applet" ]] && continue
  mkdir -p "$BOX/$(dirname "$applet")"
  ln -sf /bin/busybox "$BOX/$applet"
done < <("$BB" --list-full)
note "busybox $("$BB" 2>&1 | head -1 | awk '{print $2}') ($("$BB" --list | wc -l) applets)"

# Copy a host binary with the shared libraries it needs (ldd), so dynamically
# linked Debian tools run in the image. $1 binary, $2 destination root,
# $3 path inside the image.
copy_bin() {
  local src=$1 root=$2 dst=$3 lib
  [[ -x "$src" ]] || die "missing $src"
  mkdir -p "$root/$(dirname "$dst")"
  rm -f "$root/$dst"
  install -m 0755 "$src" "$root/$dst"
  if readelf -d "$src" 2>/dev/null | grep -q NEEDED; then
    for lib in $(ldd "$src" | awk '/=> \// {print $3} /^\t\/lib/ {print $1}'); do
      [[ -e "$BOX$lib" || -e "$root$lib" ]] && continue
      mkdir -p "$root$(dirname "$lib")"
      cp -L "$lib" "$root$lib"
    done
    note "$dst (dynamic, libraries copied: $(ldd "$src" | awk '/=> \//{printf "%s ", $1}'))"
  else
    note "$dst (static)"
  fi
}
# Same for our own binaries, without their debug information (a -g static wtp
# is ~70 MB, ~3 MB stripped; the image lives in RAM). The symbol table stays
# for backtraces; the unstripped binary is in the build tree.
copy_own_bin() {
  copy_bin "$@"
  strip --strip-debug "$2/$3" && note "$3: debug information stripped ($(du -h "$2/$3" | cut -f1))"
}
copy_bin "$(command -v ip)" "$BOX" /usr/sbin/ip           # iproute2: `type can bitrate`, `type vcan`
copy_bin "$(command -v candump)" "$BOX" /usr/bin/candump
copy_bin "$(command -v cansend)" "$BOX" /usr/bin/cansend
copy_bin "$(command -v comedi_config)" "$BOX" /usr/sbin/comedi_config
# ld.so must sit at the path the binaries name.
[[ -e "$BOX/lib64/ld-linux-x86-64.so.2" ]] || cp -L /lib64/ld-linux-x86-64.so.2 "$BOX/lib64/"

# ---- 3. kernel modules -----------------------------------------------------------
declare -A DEPS=() PARAMS=() EMITTED=() BYNAME=()
while IFS=: read -r mod deps; do
  DEPS["$mod"]=$deps
  b=${mod##*/}; b=${b%.ko*}; BYNAME["${b//-/_}"]=$mod
done < "$KMOD/modules.dep"
mod_path() {  # module name (- or _) -> path relative to the modules dir
  local n=${1//-/_}
  [[ -n "${BYNAME[$n]:-}" ]] && echo "${BYNAME[$n]}"
}
ORDER=()
visit() {  # depth-first: dependencies before the module
  local p=$1 d
  [[ -n "${EMITTED[$p]:-}" ]] && return 0
  EMITTED["$p"]=1
  for d in ${DEPS[$p]}; do visit "$d"; done
  ORDER+=("$p")
}
mkdir -p "$BOX/lib/modules/$KVER"
cp "$KMOD"/modules.{order,builtin,builtin.modinfo} "$BOX/lib/modules/$KVER/" 2>/dev/null || true
declare -A ALLMODS=()
for profile in box emu; do
  EMITTED=(); ORDER=(); PARAMS=()
  while read -r prof name params; do
    [[ -z "$prof" || "$prof" == \#* ]] && continue
    [[ "$prof" == all || "$prof" == "$profile" ]] || continue
    p=$(mod_path "$name") || die "board/modules.txt: module '$name' not in kernel $KVER"
    PARAMS["$p"]=${params:-}
    visit "$p"
  done < "$ROOT/board/modules.txt"
  list="$BOX/lib/modules/$KVER/load-$profile.list"
  : > "$list"
  for p in "${ORDER[@]}"; do
    echo "$p ${PARAMS[$p]:-}" >> "$list"
    ALLMODS["$p"]=1
  done
  note "modules ($profile): $(for p in "${ORDER[@]}"; do b=$(basename "$p"); printf '%s ' "${b%.ko*}"; done)"
done
for p in "${!ALLMODS[@]}"; do
  mkdir -p "$BOX/lib/modules/$KVER/$(dirname "$p")"
  case "$p" in
    *.ko)     cp "$KMOD/$p" "$BOX/lib/modules/$KVER/$p" ;;
    # busybox insmod loads plain .ko only: decompress here.
    *.ko.xz)  xz -dc "$KMOD/$p" > "$BOX/lib/modules/$KVER/${p%.xz}" ;;
    *.ko.zst) zstd -qdc "$KMOD/$p" > "$BOX/lib/modules/$KVER/${p%.zst}" ;;
    *.ko.gz)  gzip -dc "$KMOD/$p" > "$BOX/lib/modules/$KVER/${p%.gz}" ;;
  esac
done
sed -i -E 's/\.ko\.(xz|zst|gz)( |$)/.ko\2/' "$BOX/lib/modules/$KVER"/load-*.list
grep -E "^($(printf '%s|' "${!ALLMODS[@]}" | sed 's/[.]/\\./g; s/|$//')):" "$KMOD/modules.dep" \
  | sed -E 's/\.ko\.(xz|zst|gz)/.ko/g' > "$BOX/lib/modules/$KVER/modules.dep"

# ---- 4. init, board files, wtp ----------------------------------------------------
install -m 0755 "$ROOT/board/init" "$BOX/init"
install -m 0755 "$ROOT/board/wtp-supervise" "$BOX/usr/sbin/wtp-supervise"
install -m 0644 "$ROOT/board/board.conf" "$BOX/etc/wtp/board.conf"
install -m 0644 "$ROOT/board/box.yaml" "$BOX/etc/wtp/box.yaml"
install -m 0644 "$ROOT/board/box-emu.yaml" "$BOX/etc/wtp/box-emu.yaml"
[[ -f "$ROOT/board/wtp.dbc" ]] && install -m 0644 "$ROOT/board/wtp.dbc" "$BOX/etc/wtp/wtp.dbc"
# c4g.sim of the configs (relative to /etc/wtp): the simulated controller's
# parameters, used when a config switches to board c4g: sim (bench without a C4G).
[[ -f "$ROOT/config/c4g_sim.yaml" ]] && install -m 0644 "$ROOT/config/c4g_sim.yaml" "$BOX/etc/wtp/c4g_sim.yaml"
[[ -f "$ROOT/data/FT8578-SI-130-10.cal" ]] && install -m 0644 "$ROOT/data/FT8578-SI-130-10.cal" "$BOX/etc/wtp/"
echo "root:x:0:0:root:/root:/bin/sh" > "$BOX/etc/passwd"
echo "root:x:0:" > "$BOX/etc/group"
printf '127.0.0.1 localhost wtp-box\n' > "$BOX/etc/hosts"
: > "$BOX/etc/fstab"

# HOOK(wtp): the statically linked firmware. `make static` puts it in
# build/static/wtp; a static build/wtp is taken too. WTP_BIN=path overrides.
WTP_SRC=${WTP_BIN:-}
if [[ -z "$WTP_SRC" ]]; then
  for c in "$BUILD/static/wtp" "$BUILD/wtp"; do
    [[ -x "$c" ]] && ! readelf -d "$c" 2>/dev/null | grep -q NEEDED && { WTP_SRC=$c; break; }
  done
  if [[ -z "$WTP_SRC" && -x "$BUILD/wtp" ]]; then
    say "WARNING: $BUILD/wtp is dynamically linked; copying its shared libraries (build it with make static for the box)"
    WTP_SRC="$BUILD/wtp"
  fi
fi
if [[ -n "$WTP_SRC" ]]; then
  copy_own_bin "$WTP_SRC" "$BOX" /usr/bin/wtp
  WTP_IN=yes
  say "wtp: $WTP_SRC"
else
  WTP_IN=no
  note "/usr/bin/wtp ABSENT (not built yet)"
  say "wtp is not built ($BUILD/static/wtp, $BUILD/wtp): the image is built without it"
fi
GITREV=$(git -C "$ROOT" rev-parse --short HEAD 2>/dev/null || echo unknown)
{
  echo "rev=$GITREV"
  echo "kernel=$KVER"
  echo "wtp=$WTP_IN"
} > "$BOX/etc/image-info"

# ---- 5. test overlay --------------------------------------------------------------
CFLAGS_T="-O2 -Wall -Wextra -Werror -static"
gcc $CFLAGS_T "$ROOT/tests/target/pendant_send.c" -o "$TST/test/bin/pendant_send"
gcc $CFLAGS_T "$ROOT/tests/target/comedi_stream.c" -lcomedi -lm -o "$TST/test/bin/comedi_stream"
note "/test/bin/pendant_send (static, tests/target/pendant_send.c)"
note "/test/bin/comedi_stream (static, tests/target/comedi_stream.c, libcomedi.a)"
install -m 0755 "$ROOT/tests/target/run-tests.sh" "$TST/test/run-tests.sh"
for f in "$ROOT"/tests/target/*.awk "$ROOT"/tests/target/*.sh; do
  [[ -f "$f" ]] && install -m 0755 "$f" "$TST/test/"
done
copy_bin "$(command -v cyclictest)" "$TST" /test/bin/cyclictest
C4G_SRC=""
for c in "$BUILD/static/c4g_sim" "$BUILD/c4g_sim"; do [[ -x "$c" ]] && { C4G_SRC=$c; break; }; done
if [[ -n "$C4G_SRC" ]]; then copy_own_bin "$C4G_SRC" "$TST" /test/bin/c4g_sim; else note "/test/bin/c4g_sim ABSENT (not built yet)"; fi
[[ -f "$ROOT/config/c4g_sim.yaml" ]] && install -m 0644 "$ROOT/config/c4g_sim.yaml" "$TST/test/c4g_sim.yaml"
[[ -n "$C4G_SRC" && ! -f "$TST/test/c4g_sim.yaml" ]] && die "c4g_sim is built but config/c4g_sim.yaml is missing"

# ---- 6. archives --------------------------------------------------------------------
mkcpio() {  # $1 tree, $2 output .cpio.gz (owner root, sorted, fixed mtimes)
  find "$1" -exec touch -h -d @0 {} +
  (cd "$1" && find . -mindepth 1 -print0 | LC_ALL=C sort -z |
     cpio --null --create --format=newc --owner=0:0 --quiet --reproducible) | gzip -9n > "$2.tmp"
  mv "$2.tmp" "$2"
}
mkcpio "$BOX" "$OUT/initramfs.cpio.gz"
mkcpio "$TST" "$OUT/test-overlay.cpio.gz"
cp "$KX/boot/vmlinuz-$KVER" "$OUT/vmlinuz"
cp "$KX/boot/config-$KVER" "$OUT/config"
cp "$ROOT/board/cmdline.txt" "$OUT/cmdline.txt"
{
  echo "kernel $KVER from $KPKG $KDEB_VER"
  echo "wtp in image: $WTP_IN"
  cat "$MANIFEST"
} > "$MANIFEST.tmp" && mv "$MANIFEST.tmp" "$MANIFEST"
say "$(du -h "$OUT/vmlinuz" | cut -f1) vmlinuz, $(du -h "$OUT/initramfs.cpio.gz" | cut -f1) initramfs.cpio.gz," \
    "$(du -h "$OUT/test-overlay.cpio.gz" | cut -f1) test-overlay.cpio.gz in $OUT (wtp: $WTP_IN)"
