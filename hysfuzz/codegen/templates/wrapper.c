{{ banner }}#include <math.h>
#include <string.h>

#include "{{ name }}_casadi.h"
#include "{{ name }}.h"

/* static work arrays, sized for the larger of the two generated functions (no heap) */
#define {{ N }}_SZ_ARG {{ wr['sz_arg'] }}
#define {{ N }}_SZ_RES {{ wr['sz_res'] }}
#define {{ N }}_SZ_IW {{ wr['sz_iw'] }}
#define {{ N }}_SZ_W {{ wr['sz_w'] }}

/* compile-time checks that the arrays are large enough */
typedef char {{ name }}_check_arg[({{ N }}_SZ_ARG >= {{ name }}_cs_step_SZ_ARG && {{ N }}_SZ_ARG >= {{ name }}_cs_law_SZ_ARG) ? 1 : -1];
typedef char {{ name }}_check_res[({{ N }}_SZ_RES >= {{ name }}_cs_step_SZ_RES && {{ N }}_SZ_RES >= {{ name }}_cs_law_SZ_RES) ? 1 : -1];
typedef char {{ name }}_check_iw[({{ N }}_SZ_IW >= {{ name }}_cs_step_SZ_IW && {{ N }}_SZ_IW >= {{ name }}_cs_law_SZ_IW) ? 1 : -1];
typedef char {{ name }}_check_w[({{ N }}_SZ_W >= {{ name }}_cs_step_SZ_W && {{ N }}_SZ_W >= {{ name }}_cs_law_SZ_W) ? 1 : -1];

static const casadi_real* {{ name }}_arg[{{ N }}_SZ_ARG];
static casadi_real* {{ name }}_res[{{ N }}_SZ_RES];
static casadi_int {{ name }}_iw[{{ N }}_SZ_IW];
static casadi_real {{ name }}_w[{{ N }}_SZ_W];
static casadi_real {{ name }}_z_next[{{ N }}_NZ];
static casadi_real {{ name }}_m_next[2];

/* the scenario's initial controller state z(0) */
static const double {{ name }}_z0[{{ N }}_NZ] = {
    {{ z0|c_array }}
};
static const double {{ name }}_u0 = {{ u0|fmt('.17g') }};
/* the direction memory at start, Controller.initial_memory(u0) = [v_ext, s_prev] */
static const double {{ name }}_m0[2] = { {{ m0|c_array }} };

static int {{ name }}_all_finite(const {{ name }}_real* v, int len) {
  int i;
  for (i = 0; i < len; ++i) {
    if (!isfinite(v[i])) return 0;
  }
  return 1;
}

void {{ name }}_init({{ name }}_state* st) {
  int i;
  if (!st) return;
  for (i = 0; i < {{ N }}_NZ; ++i) st->z[i] = ({{ name }}_real){{ name }}_z0[i];
  for (i = 0; i < 2; ++i) st->m[i] = ({{ name }}_real){{ name }}_m0[i];
  st->u_prev = ({{ name }}_real){{ name }}_u0;
  st->n_steps = 0;
  st->n_rejected = 0;
}

int {{ name }}_step({{ name }}_state* st, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1], {{ name }}_real* u) {
  {{ name }}_real u_new = 0;
  if (!st || !x || !r || !u) return {{ N }}_ERR_NULL;
  *u = st->u_prev;  /* the held command, unless the step succeeds */
  if (!{{ name }}_all_finite(x, {{ N }}_N) || !{{ name }}_all_finite(r, {{ N }}_N + 1)) {
    st->n_rejected++;
    return {{ N }}_ERR_INPUT;
  }
  {{ name }}_arg[0] = st->z;
  {{ name }}_arg[1] = x;
  {{ name }}_arg[2] = r;
  {{ name }}_arg[3] = st->m;
  {{ name }}_res[0] = {{ name }}_z_next;
  {{ name }}_res[1] = &u_new;
  {{ name }}_res[2] = {{ name }}_m_next;
  if ({{ name }}_cs_step({{ name }}_arg, {{ name }}_res, {{ name }}_iw, {{ name }}_w, 0) != 0) {
    st->n_rejected++;
    return {{ N }}_ERR_EVAL;
  }
  if (!isfinite(u_new) || !{{ name }}_all_finite({{ name }}_z_next, {{ N }}_NZ) || !{{ name }}_all_finite({{ name }}_m_next, 2)) {
    st->n_rejected++;
    return {{ N }}_ERR_OUTPUT;
  }
  memcpy(st->z, {{ name }}_z_next, sizeof({{ name }}_z_next));
  memcpy(st->m, {{ name }}_m_next, sizeof({{ name }}_m_next));
  st->u_prev = u_new;
  st->n_steps++;
  *u = u_new;
  return {{ N }}_OK;
}

int {{ name }}_law(const {{ name }}_state* st, const {{ name }}_real x[{{ N }}_N], const {{ name }}_real r[{{ N }}_N + 1],
               {{ name }}_real s, {{ name }}_real* u) {
  {{ name }}_real u_new = 0;
  if (!st || !x || !r || !u) return {{ N }}_ERR_NULL;
  if (!{{ name }}_all_finite(x, {{ N }}_N) || !{{ name }}_all_finite(r, {{ N }}_N + 1) || !isfinite(s)) return {{ N }}_ERR_INPUT;
  {{ name }}_arg[0] = x;
  {{ name }}_arg[1] = st->z;
  {{ name }}_arg[2] = r;
  {{ name }}_arg[3] = &s;
  {{ name }}_res[0] = &u_new;
  if ({{ name }}_cs_law({{ name }}_arg, {{ name }}_res, {{ name }}_iw, {{ name }}_w, 0) != 0) return {{ N }}_ERR_EVAL;
  if (!isfinite(u_new)) return {{ N }}_ERR_OUTPUT;
  *u = u_new;
  return {{ N }}_OK;
}

unsigned long {{ name }}_work_bytes(void) {
  return (unsigned long)(sizeof({{ name }}_arg) + sizeof({{ name }}_res) + sizeof({{ name }}_iw) + sizeof({{ name }}_w)
                         + sizeof({{ name }}_z_next) + sizeof({{ name }}_m_next));
}
