/* pendant_send - emulated enabling device / pendant for the target test.
 *
 * Sends the pendant frame of CONTRACT.md section 7 (id 0x181, DLC 8) every
 * period (default 10 ms) on a SocketCAN interface, following a schedule of
 * segments:
 *   byte 0: bits 0-1 enabling channel A, bits 2-3 channel B (0 released,
 *           1 center, 2 panic; both channels carry the same position)
 *   byte 1: buttons (bit 0 record_point, 1 record_toggle, 2 play, 3 stop,
 *           4 reset, 5 bias)
 *   bytes 2-5: 0; byte 6: low nibble alive counter (+1 mod 16 per frame)
 *   byte 7: CRC-8 SAE J1850 (poly 0x1D, init 0xFF, xor-out 0xFF) over 0-6
 *
 * usage: pendant_send [-i IF] [-I ID] [-p PERIOD_MS] [-s SCHEDULE] [-w FILE] [-v] [-m]
 *        pendant_send -c          print the CRC of "123456789" (0x4B) and exit
 *   SCHEDULE  comma-separated POS[+BUTTONS][!]:MS segments; POS is
 *             released|center|panic, BUTTONS a hex byte, '!' sends a wrong
 *             CRC during the segment; default "released:1000"
 *   -w FILE   the first segment lasts at least its time and until FILE
 *             exists (checked before every frame; the target test creates it
 *             once the box reports `ready`)
 *   -v        print every frame sent, in candump -L format, on stdout
 *   -m        print "segment N POS crc=ok|bad t=SEC.USEC" at each segment
 *             start on stdout (CLOCK_REALTIME, as candump timestamps)
 * Exit 0 when every frame was sent, 1 on a send error, 2 on bad usage.
 * Statically linked into the test overlay; no heap after start-up.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#define MAX_SEGMENTS 32

/* CRC-8 SAE J1850: poly 0x1D, init 0xFF, no reflection, xor-out 0xFF. */
static uint8_t crc8_j1850(const uint8_t *p, size_t n) {
  uint8_t crc = 0xFF;
  for (size_t i = 0; i < n; ++i) {
    crc ^= p[i];
    for (int b = 0; b < 8; ++b)
      crc = (uint8_t)((crc & 0x80) ? (crc << 1) ^ 0x1D : (crc << 1));
  }
  return (uint8_t)(crc ^ 0xFF);
}

struct segment {
  int position;     /* 0 released, 1 center, 2 panic */
  int buttons;      /* byte 1 */
  int bad_crc;      /* 1: corrupt byte 7 */
  long duration_ms; /* > 0 */
  char name[16];
};

static int parse_schedule(const char *spec, struct segment *seg, int max) {
  char buf[1024];
  if (strlen(spec) >= sizeof buf) return -1;
  strcpy(buf, spec);
  int n = 0;
  for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok; tok = strtok_r(NULL, ",", &save)) {
    if (n >= max) return -1;
    struct segment *s = &seg[n];
    memset(s, 0, sizeof *s);
    char *colon = strrchr(tok, ':');
    if (!colon) return -1;
    *colon = '\0';
    char *end;
    s->duration_ms = strtol(colon + 1, &end, 10);
    if (*end || s->duration_ms <= 0) return -1;
    size_t len = strlen(tok);
    if (len && tok[len - 1] == '!') { s->bad_crc = 1; tok[--len] = '\0'; }
    char *plus = strchr(tok, '+');
    if (plus) {
      *plus = '\0';
      s->buttons = (int)strtol(plus + 1, &end, 16);
      if (*end || s->buttons < 0 || s->buttons > 0xFF) return -1;
    }
    if (!strcmp(tok, "released")) s->position = 0;
    else if (!strcmp(tok, "center")) s->position = 1;
    else if (!strcmp(tok, "panic")) s->position = 2;
    else return -1;
    snprintf(s->name, sizeof s->name, "%s", tok);
    ++n;
  }
  return n;
}

static void timespec_add_ns(struct timespec *t, long ns) {
  t->tv_nsec += ns;
  while (t->tv_nsec >= 1000000000L) { t->tv_nsec -= 1000000000L; t->tv_sec++; }
}

static void print_frame(const char *ifname, const struct can_frame *f) {
  struct timespec now;
  clock_gettime(CLOCK_REALTIME, &now);
  printf("(%lld.%06ld) %s %03X#", (long long)now.tv_sec, now.tv_nsec / 1000, ifname, f->can_id & CAN_SFF_MASK);
  for (int i = 0; i < f->can_dlc; ++i) printf("%02X", f->data[i]);
  printf("\n");
}

static void usage(void) {
  fprintf(stderr, "usage: pendant_send [-i IF] [-I ID] [-p PERIOD_MS] [-s POS[+BTN][!]:MS,...] [-w FILE] [-v] [-m] | -c\n");
}

int main(int argc, char **argv) {
  const char *ifname = "vcan0";
  const char *schedule = "released:1000";
  const char *waitfile = NULL;
  unsigned id = 0x181;
  long period_ms = 10;
  int verbose = 0, markers = 0, opt;
  while ((opt = getopt(argc, argv, "i:I:p:s:w:vmch")) != -1) {
    switch (opt) {
      case 'i': ifname = optarg; break;
      case 'I': id = (unsigned)strtoul(optarg, NULL, 0); break;
      case 'p': period_ms = strtol(optarg, NULL, 10); break;
      case 's': schedule = optarg; break;
      case 'w': waitfile = optarg; break;
      case 'v': verbose = 1; break;
      case 'm': markers = 1; break;
      case 'c': {
        const uint8_t check[] = "123456789";
        printf("crc8_j1850(\"123456789\") = 0x%02X\n", crc8_j1850(check, 9));
        return crc8_j1850(check, 9) == 0x4B ? 0 : 1;
      }
      default: usage(); return 2;
    }
  }
  struct segment seg[MAX_SEGMENTS];
  int nseg = parse_schedule(schedule, seg, MAX_SEGMENTS);
  if (nseg <= 0 || period_ms <= 0 || id > CAN_SFF_MASK) { usage(); return 2; }

  int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (s < 0) { perror("pendant_send: socket(PF_CAN)"); return 1; }
  struct ifreq ifr;
  memset(&ifr, 0, sizeof ifr);
  snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", ifname);
  if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) { perror("pendant_send: SIOCGIFINDEX"); return 1; }
  struct sockaddr_can addr;
  memset(&addr, 0, sizeof addr);
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) { perror("pendant_send: bind"); return 1; }
  /* We only send. */
  setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, NULL, 0);

  struct timespec next;
  clock_gettime(CLOCK_MONOTONIC, &next);
  unsigned counter = 0;
  long sent = 0, errors = 0;
  for (int k = 0; k < nseg; ++k) {
    long frames = (seg[k].duration_ms + period_ms - 1) / period_ms;
    if (markers) {
      struct timespec now;
      clock_gettime(CLOCK_REALTIME, &now);
      printf("segment %d %s crc=%s t=%lld.%06ld\n", k, seg[k].name, seg[k].bad_crc ? "bad" : "ok",
             (long long)now.tv_sec, now.tv_nsec / 1000);
      fflush(stdout);
    }
    for (long j = 0; j < frames || (k == 0 && waitfile && access(waitfile, F_OK) != 0); ++j) {
      struct can_frame f;
      memset(&f, 0, sizeof f);
      f.can_id = id;
      f.can_dlc = 8;
      f.data[0] = (uint8_t)(seg[k].position | (seg[k].position << 2));
      f.data[1] = (uint8_t)seg[k].buttons;
      f.data[6] = (uint8_t)(counter & 0x0F);
      f.data[7] = crc8_j1850(f.data, 7);
      if (seg[k].bad_crc) f.data[7] ^= 0xA5;
      counter = (counter + 1) & 0x0F;
      if (write(s, &f, sizeof f) != (ssize_t)sizeof f) {
        if (errors++ < 5) fprintf(stderr, "pendant_send: write: %s\n", strerror(errno));
      } else {
        ++sent;
        if (verbose) print_frame(ifname, &f);
      }
      timespec_add_ns(&next, period_ms * 1000000L);
      while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, NULL) == EINTR) {}
    }
  }
  fflush(stdout);
  fprintf(stderr, "pendant_send: %ld frames sent, %ld errors\n", sent, errors);
  close(s);
  return errors ? 1 : 0;
}
