{{ header }}
#ifndef {{ guard }}
#define {{ guard }}

#ifdef __cplusplus
extern "C" {
#endif

// The arithmetic: {{ precision_doc }}.
#define {{ upper }}_PRECISION "{{ precision }}"

// The number of observation components.
#define {{ upper }}_N_OBS {{ n_obs }}
// The number of actions.
#define {{ upper }}_N_ACTIONS {{ n_actions }}

// Writes every action's score for the observation `obs` into `scores`.
void {{ name }}_scores(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} scores[{{ upper }}_N_ACTIONS]);

// The chosen action for the observation `obs`: the first index with the greatest score.
int {{ name }}_act(const {{ real }} obs[{{ upper }}_N_OBS]);

#ifdef __cplusplus
}
#endif

#endif // {{ guard }}
