{{ banner }}/* Example program for the exported controller {{ name }}.
 *
 * Build: make   (or: gcc {{ cflags }} -o {{ name }}_demo main.c {{ name }}.c {{ name }}_casadi.c{% if plant %} {{ name }}_plant.c{% endif %} -lm)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "{{ name }}_casadi.h"
#include "{{ name }}.h"
{% if plant %}
#include "{{ name }}_plant.h"
{% endif %}

static void usage(const char* prog) {
  fprintf(stderr,
          "usage:\n"
{% if plant %}
          "  %s [T]            closed loop with the {{ scenario_name }} plant for T s (default {{ T|fmt("g") }}), prints t y y_m u\n"
"  %s --recorded{% else %}
          "  %s --recorded{% endif %} FILE  read rows x1..x{{ n }} r0..r{{ n }} (commas or blanks; - for stdin), "
          "print u per row\n"
          "  %s --bench N        time at least N calls of {{ name }}_step{% if plant %} on its recorded closed loop{% endif %}\n"
          "  %s --info           sizes and memory\n",
          {% if plant %}prog, {% endif %}prog, prog, prog);
}
{% if plant %}

/* rd = the reference and its derivatives at t */
static void reference_at({{ name }}_plant_real t, {{ name }}_plant_real* rd) {
  const {{ name }}_plant_real* arg[{{ name }}_reference_SZ_ARG + 1];
  {{ name }}_plant_real* res[{{ name }}_reference_SZ_RES + 1];
  {{ name }}_plant_int iw[{{ name }}_reference_SZ_IW + 1];
  {{ name }}_plant_real wk[{{ name }}_reference_SZ_W + 1];
  arg[0] = &t;
  res[0] = rd;
  {{ name }}_reference(arg, res, iw, wk, 0);
}

/* (xd, hd) <- the plant over one sample from t (RK4 per sample, exact hysteresis update), u_prev = up, u = ud */
static void plant_advance({{ name }}_plant_real* xd, {{ name }}_plant_real* hd, {{ name }}_plant_real up, {{ name }}_plant_real ud, {{ name }}_plant_real t) {
  {{ name }}_plant_real xn[{{ N }}_N], hn[{{ nh }}], w;
  const {{ name }}_plant_real* arg[{{ name }}_plant_sample_SZ_ARG + 1];
  {{ name }}_plant_real* res[{{ name }}_plant_sample_SZ_RES + 1];
  {{ name }}_plant_int iw[{{ name }}_plant_sample_SZ_IW + 1];
  {{ name }}_plant_real wk[{{ name }}_plant_sample_SZ_W + 1];
  int i;
  arg[0] = xd; arg[1] = hd; arg[2] = &up; arg[3] = &ud; arg[4] = &t;
  res[0] = xn; res[1] = hn; res[2] = &w;
  {{ name }}_plant_sample(arg, res, iw, wk, 0);
  for (i = 0; i < {{ N }}_N; ++i) xd[i] = xn[i];
  for (i = 0; i < {{ nh }}; ++i) hd[i] = hn[i];
}

/* closed loop with the exported plant (RK4 per sample, exact hysteresis update) and reference */
static int run_demo(double T) {
  static const double x0[{{ N }}_N] = { {{ x0|c_array }} };
  static const double h0[{{ nh }}] = { {{ h0|c_array }} };
  {{ name }}_t st;
  {{ name }}_real x[{{ N }}_N], r[{{ N }}_N + 1], u;
  {{ name }}_plant_real xd[{{ N }}_N], hd[{{ nh }}], t, up, rd[{{ N }}_N + 1];
  long k, steps = (long)(T / {{ m['sample_time']|fmt('.17g') }} + 0.5), every = (long)(0.01 / {{ m['sample_time']|fmt('.17g') }} + 0.5);
  int i, rc;
  if (every < 1) every = 1;
  {{ name }}_init(&st);
  for (i = 0; i < {{ N }}_N; ++i) xd[i] = ({{ name }}_plant_real)x0[i];
  for (i = 0; i < {{ nh }}; ++i) hd[i] = ({{ name }}_plant_real)h0[i];
  printf("t,y,y_m,u\n");
  for (k = 0; k <= steps; ++k) {
    t = ({{ name }}_plant_real)((double)k * {{ m['sample_time']|fmt('.17g') }});  /* the designed Ts in double, as the simulator's t */
    reference_at(t, rd);
    for (i = 0; i < {{ N }}_N; ++i) x[i] = ({{ name }}_real)xd[i];
    for (i = 0; i <= {{ N }}_N; ++i) r[i] = ({{ name }}_real)rd[i];
    up = st.u_prev;
    rc = {{ name }}_step(&st, x, r, 0, &u);
    if (rc != {{ N }}_OK) fprintf(stderr, "step %ld: error %d, u held\n", k, rc);
    if (k % every == 0) printf("%.6f,%.9g,%.9g,%.9g\n", (double)t, (double)xd[0], (double)rd[0], (double)u);
    if (k == steps) break;
    plant_advance(xd, hd, up, ({{ name }}_plant_real)u, t);
  }
  fprintf(stderr, "%lu steps, %lu rejected\n", (unsigned long)st.n_steps, (unsigned long)st.n_rejected);
  return 0;
}
{% endif %}

static int run_recorded(const char* path) {
  FILE* fh = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
  {{ name }}_t st;
  {{ name }}_real x[{{ N }}_N], r[{{ N }}_N + 1], u;
  double v[2 * {{ N }}_N + 1];
  char line[4096];
  long row = 0;
  int i, rc;
  if (!fh) {
    fprintf(stderr, "cannot open %s\n", path);
    return 1;
  }
  {{ name }}_init(&st);
  while (fgets(line, sizeof line, fh)) {
    char* p = line;
    char* end;
    for (i = 0; i < 2 * {{ N }}_N + 1; ++i) {
      while (*p == ',' || *p == ' ' || *p == '\t') ++p;
      v[i] = strtod(p, &end);
      if (end == p) break;
      p = end;
    }
    if (i < 2 * {{ N }}_N + 1) continue; /* header or short line */
    for (i = 0; i < {{ N }}_N; ++i) x[i] = ({{ name }}_real)v[i];
    for (i = 0; i <= {{ N }}_N; ++i) r[i] = ({{ name }}_real)v[{{ N }}_N + i];
    rc = {{ name }}_step(&st, x, r, 0, &u);
    printf("%.17g%s\n", (double)u, rc == {{ N }}_OK ? "" : " held");
    ++row;
  }
  if (fh != stdin) fclose(fh);
  fprintf(stderr, "%ld rows, %lu rejected\n", row, (unsigned long)st.n_rejected);
  return 0;
}

{% if plant %}
/* time <name>_step on the inputs of its own closed loop (the exported plant and reference over the scenario's
 * T): the loop is run once and its x and r recorded, then the steps are replayed from init on those inputs, the
 * whole trajectory again and again until at least `calls` steps were timed */
static int run_bench(long calls) {
  {{ name }}_t st;
  {{ name }}_real *xs, *rs, u = 0;
  {{ name }}_plant_real xd[{{ N }}_N], hd[{{ nh }}], t, up, rd[{{ N }}_N + 1];
  static const double x0[{{ N }}_N] = { {{ x0|c_array }} };
  static const double h0[{{ nh }}] = { {{ h0|c_array }} };
  long k, done = 0, samples = (long)({{ T|fmt('.17g') }} / {{ m['sample_time']|fmt('.17g') }} + 0.5) + 1;
  int i;
  unsigned long rejected = 0;
  double acc = 0.0, secs;
  clock_t c0, c1;
  xs = ({{ name }}_real*)malloc(sizeof({{ name }}_real) * (size_t)samples * {{ N }}_N);
  rs = ({{ name }}_real*)malloc(sizeof({{ name }}_real) * (size_t)samples * ({{ N }}_N + 1));
  if (!xs || !rs) return 1;
  {{ name }}_init(&st);
  for (i = 0; i < {{ N }}_N; ++i) xd[i] = ({{ name }}_plant_real)x0[i];
  for (i = 0; i < {{ nh }}; ++i) hd[i] = ({{ name }}_plant_real)h0[i];
  for (k = 0; k < samples; ++k) {  /* the closed loop, recorded */
    t = ({{ name }}_plant_real)((double)k * {{ m['sample_time']|fmt('.17g') }});
    reference_at(t, rd);
    for (i = 0; i < {{ N }}_N; ++i) xs[k * {{ N }}_N + i] = ({{ name }}_real)xd[i];
    for (i = 0; i <= {{ N }}_N; ++i) rs[k * ({{ N }}_N + 1) + i] = ({{ name }}_real)rd[i];
    up = st.u_prev;
    if ({{ name }}_step(&st, xs + k * {{ N }}_N, rs + k * ({{ N }}_N + 1), 0, &u) != {{ N }}_OK) ++rejected;
    plant_advance(xd, hd, up, ({{ name }}_plant_real)u, t);
  }
  c0 = clock();
  while (done < calls) {  /* the timed replay */
    {{ name }}_init(&st);
    for (k = 0; k < samples; ++k) {
      if ({{ name }}_step(&st, xs + k * {{ N }}_N, rs + k * ({{ N }}_N + 1), 0, &u) != {{ N }}_OK) ++rejected;
      acc += (double)u;
    }
    done += samples;
  }
  c1 = clock();
  secs = (double)(c1 - c0) / CLOCKS_PER_SEC;
  printf("%ld calls of {{ name }}_step on the recorded closed loop in %.3f s: %.1f ns per call (checksum %.6g, "
         "rejected %lu)\n", done, secs, 1e9 * secs / (double)done, acc, rejected);
  free(xs);
  free(rs);
  return 0;
}
{% else %}
static int run_bench(long calls) {
  {{ name }}_t st;
  {{ name }}_real x[{{ N }}_N], r[{{ N }}_N + 1], u = 0;
  double acc = 0.0, secs;
  long k;
  int i;
  unsigned long rejected = 0;
  clock_t c0, c1;
  {{ name }}_init(&st);
  c0 = clock();
  for (k = 0; k < calls; ++k) {
    double ph = 1e-3 * (double)(k % 6283);
    for (i = 0; i <= {{ N }}_N; ++i) r[i] = ({{ name }}_real)(0.5 * sin(ph + 1.5707963267948966 * i));
    for (i = 0; i < {{ N }}_N; ++i) x[i] = r[i] + ({{ name }}_real)0.01;
    if ({{ name }}_step(&st, x, r, 0, &u) != {{ N }}_OK) ++rejected;
    acc += (double)u;
    if (k % 1000 == 999) {  /* keep the parameters near their start: the inputs are not a closed loop */
      {{ name }}_real up = st.u_prev, m0 = st.m[0], m1 = st.m[1];
      {{ name }}_init(&st);
      st.u_prev = up;
      st.m[0] = m0;
      st.m[1] = m1;
    }
  }
  c1 = clock();
  secs = (double)(c1 - c0) / CLOCKS_PER_SEC;
  printf("%ld calls of {{ name }}_step in %.3f s: %.1f ns per call (checksum %.6g, rejected %lu)\n",
         calls, secs, 1e9 * secs / (double)calls, acc, rejected);
  return 0;
}
{% endif %}

int main(int argc, char** argv) {
  if (argc >= 2 && strcmp(argv[1], "--info") == 0) {
    printf("n = %d, n_z = %d, n_p = %d, Ts = %g s, sizeof(real) = %d, instance %lu bytes, work %lu bytes\n",
           {{ N }}_N, {{ N }}_NZ, {{ N }}_NP, (double){{ N }}_TS, (int)sizeof({{ name }}_real), {{ name }}_sizeof(), {{ name }}_work_bytes());
    return 0;
  }
  if (argc >= 3 && strcmp(argv[1], "--bench") == 0) return run_bench(atol(argv[2]));
  if (argc >= 3 && strcmp(argv[1], "--recorded") == 0) return run_recorded(argv[2]);
{% if plant %}
  if (argc == 1 || (argc == 2 && argv[1][0] != '-'))
    return run_demo(argc == 2 ? atof(argv[1]) : {{ T|fmt('.17g') }});
{% else %}

{% endif %}
  usage(argv[0]);
  return 2;
}
