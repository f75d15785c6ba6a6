/* comedi_stream - streaming acquisition self-check for the target test.
 *
 * Runs a Comedi streaming command (scan_begin_src = TRIG_TIMER at the given
 * period, convert_src = TRIG_NOW, stop_src = TRIG_COUNT) on the analog input
 * subdevice, reads the scans from the device file and prints, per channel,
 * the statistics the target test judges: min/max/mean volts, the levels of a
 * two-level (square) signal split at the mid value, the number of level
 * transitions and the median run length between transitions (in scans).
 *
 * usage: comedi_stream [-f DEV] [-s SUBDEV] [-c CH[,CH...]] [-r RANGE]
 *                      [-p SCAN_PERIOD_NS] [-n SCANS]
 * defaults: /dev/comedi0, subdevice 0, channel 1, range 0, 100000 ns, 10000
 * Output (key=value, one line for the command, one per channel):
 *   comedi_stream: board=NAME subdev=S scan_begin_ns=P rate_hz=R scans=N wall_s=W
 *   chan=C min_v=.. max_v=.. mean_v=.. low_v=.. high_v=.. transitions=T median_run=M
 * Exit 0 when all scans were read, 1 on a Comedi error, 2 on bad usage.
 * Later `wtp` itself does this acquisition; this program is the check that
 * the kernel side (driver, buffer, command) works in the image.
 */
#define _GNU_SOURCE
#include <comedilib.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#define MAX_CH 16

static int cmp_long(const void *a, const void *b) {
  long x = *(const long *)a, y = *(const long *)b;
  return (x > y) - (x < y);
}

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
  const char *devname = "/dev/comedi0";
  unsigned subdev = 0, range = 0, period_ns = 100000, nscans = 10000;
  unsigned chans[MAX_CH];
  unsigned nch = 0;
  int opt;
  while ((opt = getopt(argc, argv, "f:s:c:r:p:n:h")) != -1) {
    switch (opt) {
      case 'f': devname = optarg; break;
      case 's': subdev = (unsigned)atoi(optarg); break;
      case 'c': {
        char *p = optarg;
        while (*p && nch < MAX_CH) {
          chans[nch++] = (unsigned)strtoul(p, &p, 10);
          if (*p == ',') ++p;
          else if (*p) { fprintf(stderr, "comedi_stream: bad channel list\n"); return 2; }
        }
        break;
      }
      case 'r': range = (unsigned)atoi(optarg); break;
      case 'p': period_ns = (unsigned)strtoul(optarg, NULL, 10); break;
      case 'n': nscans = (unsigned)strtoul(optarg, NULL, 10); break;
      default:
        fprintf(stderr, "usage: comedi_stream [-f DEV] [-s SUBDEV] [-c CH,..] [-r RANGE] [-p NS] [-n SCANS]\n");
        return 2;
    }
  }
  if (nch == 0) chans[nch++] = 1;
  if (nscans == 0 || period_ns == 0) return 2;

  comedi_t *dev = comedi_open(devname);
  if (!dev) { comedi_perror(devname); return 1; }
  comedi_set_global_oor_behavior(COMEDI_OOR_NUMBER);
  int subflags = comedi_get_subdevice_flags(dev, subdev);
  size_t sample_size = (subflags & SDF_LSAMPL) ? sizeof(lsampl_t) : sizeof(sampl_t);
  lsampl_t maxdata[MAX_CH];
  comedi_range *rng[MAX_CH];
  unsigned chanlist[MAX_CH];
  for (unsigned i = 0; i < nch; ++i) {
    maxdata[i] = comedi_get_maxdata(dev, subdev, chans[i]);
    rng[i] = comedi_get_range(dev, subdev, chans[i], range);
    if (!rng[i] || maxdata[i] == 0) { comedi_perror("comedi_get_range"); return 1; }
    chanlist[i] = CR_PACK(chans[i], range, AREF_GROUND);
  }

  comedi_cmd cmd;
  memset(&cmd, 0, sizeof cmd);
  cmd.subdev = subdev;
  cmd.flags = 0;
  cmd.start_src = TRIG_NOW;
  cmd.start_arg = 0;
  cmd.scan_begin_src = TRIG_TIMER;
  cmd.scan_begin_arg = period_ns;
  cmd.convert_src = TRIG_NOW;
  cmd.convert_arg = 0;
  cmd.scan_end_src = TRIG_COUNT;
  cmd.scan_end_arg = nch;
  cmd.stop_src = TRIG_COUNT;
  cmd.stop_arg = nscans;
  cmd.chanlist = chanlist;
  cmd.chanlist_len = nch;
  int rc = comedi_command_test(dev, &cmd);
  if (rc != 0) rc = comedi_command_test(dev, &cmd);
  if (rc != 0) {
    fprintf(stderr, "comedi_stream: command_test returned %d (scan_begin_arg now %u)\n", rc, cmd.scan_begin_arg);
    return 1;
  }
  if (cmd.scan_begin_arg != period_ns)
    fprintf(stderr, "comedi_stream: driver adjusted the scan period to %u ns\n", cmd.scan_begin_arg);

  size_t total = (size_t)nscans * nch;
  unsigned char *raw = malloc(total * sample_size);
  double *v = malloc(total * sizeof(double));
  long *runs = malloc((size_t)nscans * sizeof(long));
  if (!raw || !v || !runs) { fprintf(stderr, "comedi_stream: out of memory\n"); return 1; }

  double t0 = now_s();
  if (comedi_command(dev, &cmd) < 0) { comedi_perror("comedi_command"); return 1; }
  int fd = comedi_fileno(dev);
  size_t want = total * sample_size, got = 0;
  while (got < want) {
    ssize_t n = read(fd, raw + got, want - got);
    if (n < 0) {
      if (errno == EINTR) continue;
      perror("comedi_stream: read");
      return 1;
    }
    if (n == 0) break; /* end of acquisition */
    got += (size_t)n;
  }
  double wall = now_s() - t0;
  comedi_cancel(dev, subdev);
  if (got < want) {
    fprintf(stderr, "comedi_stream: only %zu of %zu bytes\n", got, want);
    return 1;
  }
  for (size_t k = 0; k < total; ++k) {
    lsampl_t d = sample_size == sizeof(lsampl_t) ? ((lsampl_t *)raw)[k] : ((sampl_t *)raw)[k];
    unsigned i = (unsigned)(k % nch);
    v[k] = comedi_to_phys(d, rng[i], maxdata[i]);
  }
  printf("comedi_stream: board=%s subdev=%u scan_begin_ns=%u rate_hz=%.1f scans=%u wall_s=%.3f\n",
         comedi_get_board_name(dev), subdev, cmd.scan_begin_arg, 1e9 / cmd.scan_begin_arg, nscans, wall);
  for (unsigned i = 0; i < nch; ++i) {
    double mn = 1e300, mx = -1e300, sum = 0;
    for (unsigned s = 0; s < nscans; ++s) {
      double x = v[(size_t)s * nch + i];
      if (x < mn) mn = x;
      if (x > mx) mx = x;
      sum += x;
    }
    double mid = 0.5 * (mn + mx);
    double lo_sum = 0, hi_sum = 0;
    long lo_n = 0, hi_n = 0, transitions = 0, nruns = 0, run = 0;
    int prev = -1;
    for (unsigned s = 0; s < nscans; ++s) {
      double x = v[(size_t)s * nch + i];
      int hi = x > mid;
      if (hi) { hi_sum += x; ++hi_n; } else { lo_sum += x; ++lo_n; }
      if (prev >= 0 && hi != prev) {
        /* The first run is cut by the start of the acquisition: skip it. */
        if (transitions > 0) runs[nruns++] = run;
        ++transitions;
        run = 0;
      }
      ++run;
      prev = hi;
    }
    long median = 0;
    if (nruns > 0) {
      qsort(runs, (size_t)nruns, sizeof(long), cmp_long);
      median = runs[nruns / 2];
    }
    printf("chan=%u min_v=%.4f max_v=%.4f mean_v=%.4f low_v=%.4f high_v=%.4f transitions=%ld median_run=%ld\n",
           chans[i], mn, mx, sum / nscans, lo_n ? lo_sum / lo_n : 0.0, hi_n ? hi_sum / hi_n : 0.0, transitions,
           median);
  }
  free(raw);
  free(v);
  free(runs);
  comedi_close(dev);
  return 0;
}
