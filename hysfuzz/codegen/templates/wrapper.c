{{ banner }}#include <math.h>
#include <string.h>

#include "{{ name }}_casadi.h"
#include "{{ name }}.h"

/* compile-time checks: the instance's work arrays are large enough for both generated functions */
typedef char {{ name }}_check_arg[({{ N }}_SZ_ARG >= {{ name }}_cs_step_SZ_ARG && {{ N }}_SZ_ARG >= {{ name }}_cs_law_SZ_ARG) ? 1 : -1];
typedef char {{ name }}_check_res[({{ N }}_SZ_RES >= {{ name }}_cs_step_SZ_RES && {{ N }}_SZ_RES >= {{ name }}_cs_law_SZ_RES) ? 1 : -1];
typedef char {{ name }}_check_iw[({{ N }}_SZ_IW >= {{ name }}_cs_step_SZ_IW && {{ N }}_SZ_IW >= {{ name }}_cs_law_SZ_IW) ? 1 : -1];
typedef char {{ name }}_check_w[({{ N }}_SZ_W >= {{ name }}_cs_step_SZ_W && {{ N }}_SZ_W >= {{ name }}_cs_law_SZ_W) ? 1 : -1];

const {{ name }}_params_t {{ name }}_params_default = {
{% for f in fields %}
  {% if f.vector %}{ {{ defaults[f.name]|c_real_array }} }{% else %}{{ defaults[f.name][0]|c_real }}{% endif %},  /* {{ f.name }} */
{% endfor %}
};

/* the scenario's initial controller state z(0), the initial command u0 and direction memory [u0, 0] */
static const {{ name }}_real {{ name }}_z0[{{ N }}_NZ] = {
    {{ z0|c_real_array }}
};
static const {{ name }}_real {{ name }}_u0 = {{ u0|c_real }};
static const {{ name }}_real {{ name }}_m0[2] = { {{ m0|c_real_array }} };

static int {{ name }}_all_finite(const {{ name }}_real* v, int len) {
  int i;
  for (i = 0; i < len; ++i) {
    if (!isfinite(v[i])) return 0;
  }
  return 1;
}

{% if fields|selectattr("rule", "equalto", "hurwitz")|list %}
/* Routh-Hurwitz test of s^n + k[0] s^(n-1) + ... + k[n-1]: every first-column element of the Routh table > 0 */
static int {{ name }}_hurwitz(const {{ name }}_real* k, int n) {
  {{ name }}_real a[{{ N }}_N + 1], r0[{{ N }}_N / 2 + 2], r1[{{ N }}_N / 2 + 2], nx[{{ N }}_N / 2 + 2];
  const int len = n / 2 + 2;
  int i, j;
  a[0] = 1;
  for (i = 0; i < n; ++i) a[i + 1] = k[i];
  for (j = 0; j < len; ++j) {
    r0[j] = 2 * j <= n ? a[2 * j] : 0;
    r1[j] = 2 * j + 1 <= n ? a[2 * j + 1] : 0;
  }
  for (i = 1; i <= n; ++i) {
    if (!(r1[0] > 0)) return 0;
    for (j = 0; j + 1 < len; ++j) nx[j] = (r1[0] * r0[j + 1] - r0[0] * r1[j + 1]) / r1[0];
    nx[len - 1] = 0;
    for (j = 0; j < len; ++j) {
      r0[j] = r1[j];
      r1[j] = nx[j];
    }
  }
  return 1;
}
{% endif %}

/* the index of the first field of p that breaks its rule, or -1 */
static int {{ name }}_bad_field(const {{ name }}_params_t* p) {
{% for f in fields %}
{% set v = "p->" ~ f.name %}
{% if f.vector %}
  if (!{{ name }}_all_finite({{ v }}, {{ f.size }}){% if f.rule == "positive" %}{% for i in range(f.size) %} || !({{ v }}[{{ i }}] > 0){% endfor %}{% elif f.rule == "nonnegative" %}{% for i in range(f.size) %} || !({{ v }}[{{ i }}] >= 0){% endfor %}{% elif f.rule == "hurwitz" %} || !{{ name }}_hurwitz({{ v }}, {{ f.size }}){% elif f.rule == "last_positive" %} || !({{ v }}[{{ f.size - 1 }}] > 0){% endif %}) return {{ N }}_P_{{ f.name }};
{% elif f.rule == "width" %}
  if (!isfinite({{ v }}) || !({{ v }} >= 0) || !({{ v }} <= p->band)) return {{ N }}_P_{{ f.name }};  /* 0 <= width <= band */
{% elif f.rule == "dt_max" %}
  if (!isfinite({{ v }}) || !({{ v }} >= p->Ts)) return {{ N }}_P_{{ f.name }};  /* finite, >= Ts */
{% elif f.rule == "limit" %}
  if (isnan({{ v }}) || !({{ v }} > 0)) return {{ N }}_P_{{ f.name }};  /* > 0, INFINITY for none */
{% else %}
  if (!isfinite({{ v }}){% if f.rule == "positive" %} || !({{ v }} > 0){% elif f.rule == "nonnegative" %} || !({{ v }} >= 0){% endif %}) return {{ N }}_P_{{ f.name }};
{% endif %}
{% endfor %}
  return -1;
}

/* p -> c->p, in the order of the generated functions' parameter input */
static void {{ name }}_pack({{ name }}_t* c) {
{% set ns = namespace(i=0) %}
{% for f in fields|selectattr("packed") %}
{% if f.vector %}
{% for j in range(f.size) %}
  c->p[{{ ns.i }}] = c->params.{{ f.name }}[{{ j }}];
{% set ns.i = ns.i + 1 %}
{% endfor %}
{% else %}
  c->p[{{ ns.i }}] = c->params.{{ f.name }};
{% set ns.i = ns.i + 1 %}
{% endif %}
{% endfor %}
}

void {{ name }}_init({{ name }}_t* c) {
  int i;
  if (!c) return;
  memset(c, 0, sizeof(*c));
  c->params = {{ name }}_params_default;
  {{ name }}_pack(c);
  for (i = 0; i < {{ N }}_NZ; ++i) c->z[i] = {{ name }}_z0[i];
  for (i = 0; i < 2; ++i) c->m[i] = {{ name }}_m0[i];
  c->u_prev = {{ name }}_u0;
}

int {{ name }}_get_params(const {{ name }}_t* c, {{ name }}_params_t* p) {
  if (!c || !p) return {{ N }}_ERR_NULL;
  *p = c->params;
  return {{ N }}_OK;
}

int {{ name }}_set_params({{ name }}_t* c, const {{ name }}_params_t* p) {
  int bad;
  if (!c || !p) return {{ N }}_ERR_NULL;
  bad = {{ name }}_bad_field(p);
  if (bad >= 0) return {{ N }}_ERR_PARAM + bad;
  c->params = *p;
  {{ name }}_pack(c);
  return {{ N }}_OK;
}

int {{ name }}_step({{ name }}_t* c, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1], {{ name }}_real dt,
               {{ name }}_real* u) {
  {{ name }}_real u_new = 0, h, ts;
  int rc;
  if (!c) return {{ N }}_ERR_NULL;
  c->status = {{ N }}_STATUS_REJECTED;  /* until the step succeeds */
  if (!x || !r || !u) return {{ N }}_ERR_NULL;
  *u = c->u_prev;  /* the held command, unless the step succeeds */
  if (!{{ name }}_all_finite(x, {{ N }}_N) || !{{ name }}_all_finite(r, {{ N }}_N + 1) || !isfinite(dt) || dt < 0) {
    c->n_rejected++;
    return {{ N }}_ERR_INPUT;
  }
  ts = c->params.Ts;
  h = dt > 0 ? dt : ts;
  if (h > c->params.dt_max) {  /* a stalled call: integrating over h would move z by many steps at once */
    c->status |= {{ N }}_STATUS_DT_MAX;
    c->n_rejected++;
    return {{ N }}_ERR_DT;
  }
  if (h > ts * (1 + c->params.dt_tol) || h < ts * (1 - c->params.dt_tol)) {
    c->status |= {{ N }}_STATUS_RATE;
    c->n_off_rate++;
  }
  c->p[0] = h;  /* the step the adaptive laws are integrated over */
  c->arg[0] = c->z;
  c->arg[1] = x;
  c->arg[2] = r;
  c->arg[3] = c->m;
  c->arg[4] = &c->u_prev;  /* the held value: the rate limit's reference */
  c->arg[5] = c->p;
  c->res[0] = c->z_next;
  c->res[1] = &u_new;
  c->res[2] = c->m_next;
  rc = {{ name }}_cs_step(c->arg, c->res, c->iw, c->w, 0);
  c->p[0] = ts;
  if (rc != 0) {
    c->n_rejected++;
    return {{ N }}_ERR_EVAL;
  }
  if (!isfinite(u_new) || !{{ name }}_all_finite(c->z_next, {{ N }}_NZ) || !{{ name }}_all_finite(c->m_next, 2)) {
    c->n_rejected++;
    return {{ N }}_ERR_OUTPUT;
  }
  memcpy(c->z, c->z_next, sizeof(c->z_next));
  memcpy(c->m, c->m_next, sizeof(c->m_next));
  c->u_prev = u_new;
  c->n_steps++;
  c->status &= ~{{ N }}_STATUS_REJECTED;
  *u = u_new;
  return {{ N }}_OK;
}

int {{ name }}_law({{ name }}_t* c, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1], {{ name }}_real s,
               {{ name }}_real* u) {
  {{ name }}_real u_new = 0;
  if (!c || !x || !r || !u) return {{ N }}_ERR_NULL;
  if (!{{ name }}_all_finite(x, {{ N }}_N) || !{{ name }}_all_finite(r, {{ N }}_N + 1) || !isfinite(s)) return {{ N }}_ERR_INPUT;
  c->arg[0] = x;
  c->arg[1] = c->z;
  c->arg[2] = r;
  c->arg[3] = &s;
  c->arg[4] = c->p;
  c->res[0] = &u_new;
  if ({{ name }}_cs_law(c->arg, c->res, c->iw, c->w, 0) != 0) return {{ N }}_ERR_EVAL;
  if (!isfinite(u_new)) return {{ N }}_ERR_OUTPUT;
  *u = u_new;  /* the law's command, not clamped (the limits act in {{ name }}_step) */
  return {{ N }}_OK;
}

unsigned long {{ name }}_sizeof(void) {
  return (unsigned long)sizeof({{ name }}_t);
}

unsigned long {{ name }}_work_bytes(void) {
  const {{ name }}_t* c = 0;
  return (unsigned long)(sizeof(c->arg) + sizeof(c->res) + sizeof(c->iw) + sizeof(c->w) + sizeof(c->z_next)
                         + sizeof(c->m_next) + sizeof(c->p));
}
