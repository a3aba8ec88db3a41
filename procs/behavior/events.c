/* What the mission and the vehicle's built-ins share: the BEHAVIOR_EVENT output and
 * the events' clock. Apart from both so that neither depends on the other for it
 * (the mission calls the built-ins; the built-ins only need these). */
#include "behavior.h"

#include <auv_behavior_event_t.h>

void events_emit(mission *m, const char *kind, const char *behavior, const char *text, int status)
{
    auv_behavior_event_t e = {
        .utime = m->event_utime,
        .sequence = ++m->event_seq,
        .kind = (char *)kind,
        .behavior = (char *)(behavior ? behavior : ""),
        .text = (char *)(text ? text : ""),
        .status = status,
    };
    auv_behavior_event_t_publish(m->out, "BEHAVIOR_EVENT", &e);
}

double events_elapsed_s(const mission *m)
{
    return ((double)m->event_utime - (double)m->start_utime) * 1e-6;
}
