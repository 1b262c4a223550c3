/* Faults of rcl below the data plane, for its tests: preloaded (LD_PRELOAD) into a node's
 * process, it makes the rcl call named by FRAME_CONVERTER_FAIL (rcl_take_serialized_message
 * or rcl_publish_serialized_message) fail with RCL_RET_ERROR from its first call on, and
 * passes every other call to rcl. Only the data plane calls these two with bytes (the
 * tests' senders publish message objects). */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>

typedef int rcl_ret_t;
enum { RCL_RET_ERROR = 1 };

/* rcl's own function: librcl.so is loaded by then (Python loads it with the data plane's
 * module, as a local dependency: not where RTLD_NEXT looks). */
static void *rcl(const char *name)
{
    void *library = dlopen("librcl.so", RTLD_LAZY | RTLD_NOLOAD);
    return library != NULL ? dlsym(library, name) : NULL;
}

static int failing(const char *name)
{
    const char *which = getenv("FRAME_CONVERTER_FAIL");
    return which != NULL && strcmp(which, name) == 0;
}

rcl_ret_t rcl_take_serialized_message(const void *s, void *msg, void *info, void *alloc)
{
    typedef rcl_ret_t (*take_t)(const void *, void *, void *, void *);
    static take_t take;
    if (failing("rcl_take_serialized_message"))
        return RCL_RET_ERROR;
    if (take == NULL)
        take = (take_t)rcl("rcl_take_serialized_message");
    return take(s, msg, info, alloc);
}

rcl_ret_t rcl_publish_serialized_message(const void *p, const void *msg, void *alloc)
{
    typedef rcl_ret_t (*publish_t)(const void *, const void *, void *);
    static publish_t publish;
    if (failing("rcl_publish_serialized_message"))
        return RCL_RET_ERROR;
    if (publish == NULL)
        publish = (publish_t)rcl("rcl_publish_serialized_message");
    return publish(p, msg, alloc);
}
