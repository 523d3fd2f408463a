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
{%- if continuous %}
// The number of actuator commands.
#define {{ upper }}_N_ACT {{ n_actions }}

// Writes every command's score (before its clip) for the observation `obs` into `scores`.
void {{ name }}_scores(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} scores[{{ upper }}_N_ACT]);

// Writes the commands for the observation `obs` into `act`: each score clipped to its
// bounds, and a NaN score gives the midpoint of its bounds:
{%- for line in clip_docs %}
//   {{ line }}
{%- endfor %}
void {{ name }}_act(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} act[{{ upper }}_N_ACT]);
{%- else %}
// The number of actions.
#define {{ upper }}_N_ACTIONS {{ n_actions }}

// Writes every action's score for the observation `obs` into `scores`.
void {{ name }}_scores(const {{ real }} obs[{{ upper }}_N_OBS], {{ real }} scores[{{ upper }}_N_ACTIONS]);

// The chosen action for the observation `obs`: the first index with the greatest score.
int {{ name }}_act(const {{ real }} obs[{{ upper }}_N_OBS]);
{%- endif %}

#ifdef __cplusplus
}
#endif

#endif // {{ guard }}
