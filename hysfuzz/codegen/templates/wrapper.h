{{ banner }}#ifndef {{ N }}_H
#define {{ N }}_H

/* Plain C99 API of the exported controller: fixed-size arrays, no heap, no writable static data.
 *
 * Every controller is one {{ name }}_t instance that owns its state, direction memory, parameters and work
 * arrays, so any number of instances run independently (different tasks or interrupt priorities). Call
 * {{ name }}_init(&c) once, optionally {{ name }}_set_params(&c, &p), then {{ name }}_step() every sample with the
 * measured state x, the reference r = [y_m, y_m', ..., y_m^(n)] and the time dt since the previous call
 * (0: the designed Ts); apply the returned u until the next call.
 *
 * Controller state (adaptive parameters), {{ nz }} values:
{% for blk, first, last in blocks %}
 *   z[{{ first }}..{{ last }}]: {{ blk|comment }}
{% endfor %}
 *
 * Direction memory m = [p, s_prev], 2 values: sgn(du/dt) is estimated on the uncompensated command
 * v = law(x, z, r, 0) by a play operator p of half-width params.band (default {{ m['direction_band']|fmt('g') }}) and a boundary
 * layer of width params.width (default {{ m['direction_width']|fmt('g') }}): s = sat((v - p_prev) / width), +-1 while v moves
 * on in one direction; s_prev is the last s (0 before v has moved).
 * Precision: {{ real }} ({{ name }}_real).
 */

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef {{ real }} {{ name }}_real;

#define {{ N }}_N {{ n }}          /* plant order: x has {{ N }}_N values, r has {{ N }}_N + 1 */
#define {{ N }}_NZ {{ nz }}        /* controller state size */
#define {{ N }}_NP {{ np }}        /* runtime parameters, packed */
#define {{ N }}_TS {{ m['sample_time']|c_real }}  /* designed sample time (s), the default params.Ts */
#define {{ N }}_SZ_ARG {{ wr['sz_arg'] }}   /* work arrays of the generated functions */
#define {{ N }}_SZ_RES {{ wr['sz_res'] }}
#define {{ N }}_SZ_IW {{ wr['sz_iw'] }}
#define {{ N }}_SZ_W {{ wr['sz_w'] }}

/* return codes of {{ name }}_step and {{ name }}_law */
#define {{ N }}_OK 0
#define {{ N }}_ERR_NULL 1      /* a NULL pointer argument: nothing done */
#define {{ N }}_ERR_INPUT 2     /* x, r or dt not finite (or dt < 0): u and z held */
#define {{ N }}_ERR_OUTPUT 3    /* u or z_next not finite: u and z held */
#define {{ N }}_ERR_EVAL 4      /* the generated function reported an error: u and z held */
#define {{ N }}_ERR_DT 5        /* dt > params.dt_max (a stalled task, a timer wrap): u, z and m held */
/* {{ name }}_set_params returns {{ N }}_OK or {{ N }}_ERR_PARAM + the index of the first bad field below */
#define {{ N }}_ERR_PARAM 100
{% for f in fields %}
#define {{ N }}_P_{{ f.name }} {{ loop.index0 }}  /* {{ f.name }}: {{ f.rule }} */
{% endfor %}

/* status bits of the last {{ name }}_step (c->status, set by every call that gets a non-NULL c) */
#define {{ N }}_STATUS_RATE 1u      /* the call interval dt was off params.Ts by more than params.dt_tol (relative) */
#define {{ N }}_STATUS_REJECTED 2u  /* the sample was rejected (an error code returned): u, z and m held */
#define {{ N }}_STATUS_DT_MAX 4u    /* dt > params.dt_max: refused ({{ N }}_ERR_DT) */

/* Call-interval watchdog. {{ name }}_step integrates the adaptive laws over dt, so a stalled task or a wrapped
 * timer (a huge dt) would move z by many normal steps at once: a dt above params.dt_max (default
 * {{ m['dt_max_ts']|fmt('g') }} Ts) is refused with {{ N }}_ERR_DT and z, m and u are held, like a bad measurement. The application
 * decides what a run of refusals means, e.g.:
 *
 *   rc = {{ name }}_step(&c, x, r, dt, &u);
 *   if (rc == {{ N }}_OK) bad_run = 0;
 *   else if (++bad_run > BAD_RUN_MAX) { u = SAFE_U; {{ name }}_init(&c); }  (a safe stop, then a fresh start)
 *   write_actuator(u);
 *
 * After one late call the next call with a normal dt continues from the held state. */

/* Runtime parameters (units of the design; see the manifest and hysfuzz's docs/codegen.md). */
typedef struct {
{% for f in fields %}
  {{ name }}_real {{ f.name }}{% if f.vector %}[{{ f.size }}]{% endif %};  /* {{ f.doc|comment }} */
{% endfor %}
} {{ name }}_params_t;

/* The design's parameters (what {{ name }}_init sets). */
extern const {{ name }}_params_t {{ name }}_params_default;

/* The instance. Public: z, m, u_prev (the state: read them; a write, e.g. restoring a saved state, is used by the
 * next step, and a non-finite value makes it return {{ N }}_ERR_OUTPUT and hold), the counters and status (read
 * only). Private, from params on: never write them; params and its packed copy p change only through
 * {{ name }}_set_params (which validates them; a direct write to c->params would not be used: the step runs on
 * p), read them with {{ name }}_get_params. */
typedef struct {
  {{ name }}_real z[{{ N }}_NZ];   /* controller state z */
  {{ name }}_real m[2];        /* direction memory [p, s_prev] */
  {{ name }}_real u_prev;      /* last (clamped) command returned, held on a rejected step */
  uint64_t n_steps;      /* successful steps */
  uint64_t n_rejected;   /* steps that returned an error and held u, z and m */
  uint64_t n_off_rate;   /* steps whose dt was off Ts (STATUS_RATE) */
  unsigned int status;   /* status bits of the last step ({{ N }}_STATUS_...) */
  /* private from here on */
  {{ name }}_params_t params;  /* the parameters in use ({{ name }}_set_params, {{ name }}_get_params) */
  {{ name }}_real p[{{ N }}_NP];   /* the same, packed for the generated code */
  /* work arrays of the generated code (no static data) */
  const {{ name }}_real* arg[{{ N }}_SZ_ARG];
  {{ name }}_real* res[{{ N }}_SZ_RES];
  int iw[{{ N }}_SZ_IW];
  {{ name }}_real w[{{ N }}_SZ_W];
  {{ name }}_real z_next[{{ N }}_NZ];
  {{ name }}_real m_next[2];
} {{ name }}_t;

/* Parameters from {{ name }}_params_default, z = z(0) of the scenario, m = [u0, 0] (at rest, no direction yet),
 * u_prev = u0, counters and status 0. */
void {{ name }}_init({{ name }}_t* c);

/* *p = the parameters in use. Returns {{ N }}_OK or {{ N }}_ERR_NULL. */
int {{ name }}_get_params(const {{ name }}_t* c, {{ name }}_params_t* p);

/* Check p (every value finite except u_max and du_max, which are > 0 or INFINITY for none; Ts > 0, the sign
 * rules of the fields above{% if fields|selectattr("rule", "equalto", "hurwitz")|list %}, k Hurwitz{% endif %}, dt_tol >= 0, Ts <= dt_max) and use it from the next
 * step on; z, m and u_prev are kept. Returns {{ N }}_OK, {{ N }}_ERR_NULL, or {{ N }}_ERR_PARAM + the field's index
 * ({{ N }}_P_...), and then leaves the parameters unchanged. */
int {{ name }}_set_params({{ name }}_t* c, const {{ name }}_params_t* p);

/* One sample: from (z, x, r, m) compute the command, clamp it to the actuator limits (|u| <= params.u_max and
 * |u - u_prev| <= params.du_max * dt, the clamp of the sampled simulation, hysfuzz.controllers.limits), advance z
 * by one explicit-Euler step of dt (dt = 0: params.Ts; the adaptation while clamped: "{{ m['limits']['adaptation_when_saturated'] }}")
 * and update m. On success c->z, c->m and c->u_prev are updated, *u is the new (clamped) command and
 * {{ N }}_OK is returned;
 * c->status has {{ N }}_STATUS_RATE set when dt is off params.Ts by more than params.dt_tol (relative).
 * On invalid input, a dt above params.dt_max ({{ N }}_ERR_DT, see the watchdog above) or a non-finite result,
 * *u = c->u_prev (the held command), z and m are unchanged, c->status has {{ N }}_STATUS_REJECTED and an
 * error code is returned. */
int {{ name }}_step({{ name }}_t* c, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1], {{ name }}_real dt,
               {{ name }}_real* u);

/* The control law alone, u = law(x, z, r, s) for a given sgn(du/dt) s in {-1, 0, 1}, not clamped to the
 * actuator limits; only the work arrays of c are written. */
int {{ name }}_law({{ name }}_t* c, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1], {{ name }}_real s,
               {{ name }}_real* u);

/* sizeof({{ name }}_t), and the bytes of its work arrays */
unsigned long {{ name }}_sizeof(void);
unsigned long {{ name }}_work_bytes(void);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* {{ N }}_H */
