{{ banner }}#ifndef {{ N }}_H
#define {{ N }}_H

/* Plain C99 API of the exported controller: fixed-size arrays, no heap.
 *
 * Call {{ name }}_init() once, then {{ name }}_step() every {{ N }}_TS seconds with the measured state x and the
 * reference r = [y_m, y_m', ..., y_m^(n)]; apply the returned u until the next call.
 *
 * Controller state (adaptive parameters), {{ nz }} values:
{% for blk, first, last in blocks %}
 *   z[{{ first }}..{{ last }}]: {{ blk|comment }}
{% endfor %}
 *
 * Direction memory m = [v_ext, s_prev], 2 values: sgn(du/dt) is estimated by a dead-band detector (band
 * {{ m['direction_band']|fmt('g') }}) on the uncompensated command v = law(x, z, r, 0); v_ext is the running extreme of v in
 * the current direction s_prev (+1, -1, or 0 before v has moved); see hysfuzz/controllers/base.py.
 *
 * Not reentrant: the work arrays are static, so call the functions of one controller from one context.
 * Precision: casadi_real (double unless compiled with -Dcasadi_real=float).
 */

#ifndef casadi_real
#define casadi_real double
#endif

#ifdef __cplusplus
extern "C" {
#endif

typedef casadi_real {{ name }}_real;

#define {{ N }}_N {{ n }}          /* plant order: x has {{ N }}_N values, r has {{ N }}_N + 1 */
#define {{ N }}_NZ {{ nz }}        /* controller state size */
#define {{ N }}_TS {{ m['sample_time']|fmt('.17g') }}  /* sample time (s) the step was generated for */

/* return codes of {{ name }}_step and {{ name }}_law */
#define {{ N }}_OK 0
#define {{ N }}_ERR_NULL 1      /* a NULL pointer argument: nothing done */
#define {{ N }}_ERR_INPUT 2     /* x or r not finite (NaN/inf): u and z held */
#define {{ N }}_ERR_OUTPUT 3    /* u or z_next not finite: u and z held */
#define {{ N }}_ERR_EVAL 4      /* the generated function reported an error: u and z held */

typedef struct {
  {{ name }}_real z[{{ N }}_NZ];   /* controller state z */
  {{ name }}_real m[2];        /* direction memory [v_ext, s_prev] */
  {{ name }}_real u_prev;      /* last command returned (held on a rejected step) */
  unsigned long n_steps;   /* successful steps */
  unsigned long n_rejected; /* steps that returned an error and held u, z and m */
} {{ name }}_state;

/* Set z to the scenario's initial parameters, m to [u0, 0] (at rest, no direction yet) and u_prev to the
 * scenario's initial input u0; counters to 0. */
void {{ name }}_init({{ name }}_state* st);

/* One sample: from (z, x, r, m) compute u, advance z by one explicit-Euler step of Ts and update m.
 * On success st->z, st->m and st->u_prev are updated, *u is the new command and {{ N }}_OK is returned.
 * On invalid input or a non-finite result, *u = st->u_prev (the held command), z and m are unchanged and an
 * error code is returned. */
int {{ name }}_step({{ name }}_state* st, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1], {{ name }}_real* u);

/* The control law alone, u = law(x, z, r, s) for a given sgn(du/dt) s in {-1, 0, 1}; st is not changed. */
int {{ name }}_law(const {{ name }}_state* st, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1],
               {{ name }}_real s, {{ name }}_real* u);

/* Bytes of the static work arrays of this module (excluding {{ name }}_state). */
unsigned long {{ name }}_work_bytes(void);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* {{ N }}_H */
