/* Preloaded into lcm-logger by the supervisor (LD_PRELOAD): gives its subscription a
 * deeper queue than liblcm's default.
 *
 * liblcm's receive thread drops a complete message when the subscription it is for
 * already has 30 received but unhandled (lcm_subscription_set_queue_capacity's
 * default), without a word and before any socket counter sees it. lcm-logger hears
 * every channel through one subscription, so a stall of its main thread of a few
 * milliseconds at warp 20 (thousands of messages a second) lost TICKs and behavior
 * events from the mission's log. lcm-logger has no option for the depth; liblcm has
 * the call, and this makes it on the subscription lcm-logger creates.
 *
 * The depth is bounded (LOGGER_QUEUE_CAPACITY): lcm-logger's handler only copies a
 * message onto its own write queue (bounded by its --max-unwritten-mb), so its
 * LCM queue is long only while the process is not scheduled at all. */
#include <dlfcn.h>
#include <stdio.h>

#include <lcm/lcm.h>

#define LOGGER_QUEUE_CAPACITY 20000

typedef lcm_subscription_t *(*subscribe_fn)(lcm_t *, const char *, lcm_msg_handler_t, void *);

lcm_subscription_t *lcm_subscribe(lcm_t *lcm, const char *channel, lcm_msg_handler_t handler, void *userdata)
{
    static subscribe_fn next;
    if (!next) {
        *(void **)&next = dlsym(RTLD_NEXT, "lcm_subscribe");
        if (!next) {
            fprintf(stderr, "auv-logger-queue: lcm_subscribe not found in liblcm: %s\n", dlerror());
            return NULL;
        }
    }
    lcm_subscription_t *sub = next(lcm, channel, handler, userdata);
    if (sub)
        lcm_subscription_set_queue_capacity(sub, LOGGER_QUEUE_CAPACITY);
    return sub;
}
