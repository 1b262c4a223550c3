# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The node's data plane: each message taken, decided and published in compiled code on rcl.

A `Plane` owns one thread of the node's. With the GIL released it waits on the node's input
subscriptions (rclpy's own, with their remaps and QoS, made without event handlers; no
executor waits on them), takes each message as serialized CDR into a buffer rmw grows as needed, makes the
one compiled decision (_pipeline.pxd's Stream.decide_cdr, the code the bag and the tests
call) and publishes every output's bytes on the node's rclpy publishers through rcl, then
counts it in the Stream's Counts. Whatever needs Python takes the GIL, then only: a message
the decision does not convert plainly (a drop and its words, an Imu without a fix, an origin
awaited, a GCRS minute's node) goes whole to `slow(kind, data)`, which is the node's
rclpy path and decides it again with the same Stream; `follow()` then gives the Stream that
decides the next message alone (None: all go to `slow`). `hold()` and `release(stream)`
bracket the control plane's changes (parameters, reset, diagnostics): a new Stream is
swapped in between two messages. With TF (the Stream's `tf_out`, publish_tf) each converted
Odometry's /tf message is written by the Stream (`write_tf`: eci -> earth) and published on
the node's /tf publisher, whose handle `tf()` gives each time a Stream is taken into use;
while it gives none, such a Stream's messages go to `slow`.

The thread also reads each input's incompatible-QoS and incompatible-type events, every
EVENTS_NS, and hands each new one to `event`: no other wait set may wait on the inputs or
on their events (with Fast DDS, an executor waiting on a subscription's events took the
data's wake-ups from this thread's wait, whose messages then waited for its timeout).
They are read, not waited on: each entity in the wait set costs every wake-up, and the
events come once per peer.
"""

from cpython.bytes cimport PyBytes_FromStringAndSize
from libc.stdint cimport int32_t, int64_t, uint8_t
from posix.time cimport clock_gettime, CLOCK_MONOTONIC, CLOCK_REALTIME, timespec

from ._cdr cimport Header, KIND_IMU, KIND_NAVSATFIX, KIND_ODOMETRY
from ._layout cimport C_OK
from ._pipeline cimport Stream

import threading
import traceback


cdef extern from '<pthread.h>' nogil:
    ctypedef struct pthread_mutex_t:
        pass
    int pthread_mutex_init(pthread_mutex_t* mutex, void* attr)
    int pthread_mutex_lock(pthread_mutex_t* mutex)
    int pthread_mutex_unlock(pthread_mutex_t* mutex)
    int pthread_mutex_destroy(pthread_mutex_t* mutex)
    ctypedef struct pthread_cond_t:
        pass
    int pthread_cond_init(pthread_cond_t* cond, void* attr)
    int pthread_cond_wait(pthread_cond_t* cond, pthread_mutex_t* mutex)
    int pthread_cond_timedwait(pthread_cond_t* cond, pthread_mutex_t* mutex,
                               const timespec* abstime)
    int pthread_cond_broadcast(pthread_cond_t* cond)
    int pthread_cond_destroy(pthread_cond_t* cond)


cdef extern from 'rcl/rcl.h' nogil:
    ctypedef int rcl_ret_t
    enum:
        RCL_RET_OK
        RCL_RET_TIMEOUT
        RCL_RET_SUBSCRIPTION_TAKE_FAILED
        RCL_RET_EVENT_TAKE_FAILED
        RCL_RET_UNSUPPORTED
    ctypedef struct rcutils_allocator_t:
        pass
    rcutils_allocator_t rcutils_get_default_allocator()
    ctypedef struct rcl_context_t:
        pass
    bint rcl_context_is_valid(const rcl_context_t* context)
    ctypedef struct rcl_subscription_t:
        pass
    ctypedef struct rcl_publisher_t:
        pass
    ctypedef struct rcl_guard_condition_t:
        pass
    ctypedef struct rcl_guard_condition_options_t:
        pass
    ctypedef struct rcl_event_t:
        pass
    ctypedef enum rcl_subscription_event_type_t:
        RCL_SUBSCRIPTION_REQUESTED_INCOMPATIBLE_QOS
        RCL_SUBSCRIPTION_INCOMPATIBLE_TYPE
    ctypedef struct rcl_wait_set_t:
        const rcl_subscription_t** subscriptions
    ctypedef struct rcl_serialized_message_t:
        uint8_t* buffer
        size_t buffer_length
        size_t buffer_capacity
    rcl_wait_set_t rcl_get_zero_initialized_wait_set()
    rcl_ret_t rcl_wait_set_init(rcl_wait_set_t* ws, size_t subscriptions, size_t guards,
                                size_t timers, size_t clients, size_t services, size_t events,
                                rcl_context_t* context, rcutils_allocator_t allocator)
    rcl_ret_t rcl_wait_set_fini(rcl_wait_set_t* ws)
    rcl_ret_t rcl_wait_set_clear(rcl_wait_set_t* ws)
    rcl_ret_t rcl_wait_set_add_subscription(rcl_wait_set_t* ws, const rcl_subscription_t* s,
                                            size_t* index)
    rcl_ret_t rcl_wait_set_add_guard_condition(rcl_wait_set_t* ws,
                                               const rcl_guard_condition_t* g, size_t* index)
    rcl_ret_t rcl_wait(rcl_wait_set_t* ws, int64_t timeout)
    rcl_event_t rcl_get_zero_initialized_event()
    rcl_ret_t rcl_subscription_event_init(rcl_event_t* event,
                                          const rcl_subscription_t* subscription,
                                          rcl_subscription_event_type_t event_type)
    rcl_ret_t rcl_take_event(const rcl_event_t* event, void* event_info)
    rcl_ret_t rcl_event_fini(rcl_event_t* event)
    rcl_guard_condition_t rcl_get_zero_initialized_guard_condition()
    rcl_guard_condition_options_t rcl_guard_condition_get_default_options()
    rcl_ret_t rcl_guard_condition_init(rcl_guard_condition_t* g, rcl_context_t* context,
                                       rcl_guard_condition_options_t options)
    rcl_ret_t rcl_guard_condition_fini(rcl_guard_condition_t* g)
    rcl_ret_t rcl_trigger_guard_condition(rcl_guard_condition_t* g)
    rcl_ret_t rcl_take_serialized_message(const rcl_subscription_t* s,
                                          rcl_serialized_message_t* msg, void* info,
                                          void* allocation)
    rcl_ret_t rcl_publish_serialized_message(const rcl_publisher_t* p,
                                             const rcl_serialized_message_t* msg,
                                             void* allocation)


cdef extern from 'rmw/events_statuses/incompatible_qos.h' nogil:
    ctypedef struct rmw_requested_qos_incompatible_event_status_t:
        int32_t total_count
        int32_t total_count_change
        int last_policy_kind


cdef extern from 'rcl/error_handling.h' nogil:
    ctypedef struct rcutils_error_string_t:
        char str[1024]
    rcutils_error_string_t rcl_get_error_string()
    void rcl_reset_error()


cdef extern from 'rmw/rmw.h' nogil:
    const char* rmw_get_implementation_identifier()
    rcl_serialized_message_t rmw_get_zero_initialized_serialized_message()
    rcl_ret_t rmw_serialized_message_init(rcl_serialized_message_t* msg, size_t size,
                                          const rcutils_allocator_t* allocator)
    rcl_ret_t rmw_serialized_message_resize(rcl_serialized_message_t* msg, size_t size)
    rcl_ret_t rmw_serialized_message_fini(rcl_serialized_message_t* msg)


# The kinds, in the order of the inputs Plane takes.
cdef int KINDS[3]
KINDS[:] = [KIND_ODOMETRY, KIND_IMU, KIND_NAVSATFIX]
# The events of each input the thread reads, in the order `event` numbers them.
cdef rcl_subscription_event_type_t EVENTS[2]
EVENTS[:] = [RCL_SUBSCRIPTION_REQUESTED_INCOMPATIBLE_QOS, RCL_SUBSCRIPTION_INCOMPATIBLE_TYPE]
# How long one wait lasts, and how often the events are read, ns: the stop flag is also
# read between waits (the guard condition wakes the wait at once).
cdef int64_t WAIT_NS = 250000000
cdef int64_t EVENTS_NS = 250000000
# After an rcl error of the wait or a take, the thread waits before it tries again, from
# the first pause doubling to the last (a failing rmw must not spin a core), ns; and it says
# errors at most once per SAY_NS, with how many it did not say.
cdef int64_t FIRST_PAUSE_NS = 1000000
cdef int64_t LAST_PAUSE_NS = 256000000
cdef int64_t SAY_NS = 1000000000
# The first size of the reused buffers, bytes (an Odometry is about 750); rmw grows the
# input's, write_output the outputs'.
cdef size_t FIRST_CAPACITY = 1024


cdef int64_t monotonic_ns() noexcept nogil:
    cdef timespec now
    clock_gettime(CLOCK_MONOTONIC, &now)
    return <int64_t>now.tv_sec * 1000000000 + now.tv_nsec


def rmw_implementation():
    """The rmw implementation rcl runs on (its identifier)."""
    return rmw_get_implementation_identifier().decode()


cdef class Plane:
    """The thread that takes, decides and publishes each input message in compiled code.

    context: rcl_context_t* (rclpy's Context.handle.pointer); inputs: per kind (Odometry,
    Imu, NavSatFix), the rcl_subscription_t* and the rcl_publisher_t* of each output, in
    the order of the Stream's outputs; fix: the rcl_publisher_t* of `fix` (0: none); slow:
    called with the GIL as slow(kind, data) (kind 0 odom, 1 imu, 2 gnss; data the CDR
    bytes) for a message the Stream does not convert plainly; follow: called with the GIL
    after each such message (whether or not slow raised) and on release(), returns the
    Stream that alone decides the next message (or None); event: called with the GIL as
    event(kind, what, total_count, total_count_change, last_policy_kind) for each event of
    an input, what 0 for a requested incompatible QoS
    (rmw_requested_qos_incompatible_event_status_t), 1 for an incompatible type
    (rmw_incompatible_type_status_t; last_policy_kind 0); failed: called with the GIL as
    failed(words) on an rcl error or an exception in Python (at most once a second, the
    rest counted in the next words), returns whether to go on. The thread ends by itself
    when the context is shut down. tf: called with the GIL whenever a Stream with TF is
    taken into use from start() on, returns the rcl_publisher_t* of /tf (0: none yet; None
    for tf: no TF at all). Start with `start`; `stop` (joins the thread, unless called from
    it) before the subscriptions and publishers are destroyed.
    """

    # The monitor between the thread and the control plane: `busy` while the thread
    # handles a message, `held` while a control caller holds it, `wanting` callers waiting
    # for it. The thread takes no message while a caller holds or waits (the handoff is
    # fair: a caller waits for one message at most, whatever the backlog).
    cdef pthread_mutex_t lock
    cdef pthread_cond_t thread_turn
    cdef pthread_cond_t control_turn
    cdef bint busy, held
    cdef int wanting
    # The control caller holding the monitor (its thread ident) and how deep.
    cdef long holder
    cdef int depth
    cdef rcl_context_t* context
    cdef rcl_wait_set_t ws
    cdef rcl_guard_condition_t wake
    cdef const rcl_subscription_t* subs[3]
    cdef rcl_event_t events[3][2]
    cdef bint has_event[3][2]
    cdef int64_t events_read
    cdef const rcl_publisher_t* pubs[3][3]
    cdef int n_pubs[3]
    cdef const rcl_publisher_t* fix_pub
    cdef const rcl_publisher_t* tf_pub
    cdef rcl_serialized_message_t taken
    cdef rcl_serialized_message_t written
    cdef Stream stream
    cdef bint direct
    cdef object slow, follow, event, failed, tf
    cdef object thread
    cdef long owner
    cdef int stopping
    cdef bint ready
    # Errors: the pause before the next try, when they were last said, how many since.
    cdef int64_t pause_ns, said_ns
    cdef int64_t unsaid
    # Where the exceptions already said with their traceback came from.
    cdef set tracebacks
    cdef readonly int64_t fast_messages
    cdef readonly int64_t slow_messages
    cdef readonly int64_t errors

    def __cinit__(self):
        cdef int k, e
        pthread_mutex_init(&self.lock, NULL)
        pthread_cond_init(&self.thread_turn, NULL)
        pthread_cond_init(&self.control_turn, NULL)
        self.busy, self.held, self.wanting, self.holder, self.depth = False, False, 0, 0, 0
        self.ws = rcl_get_zero_initialized_wait_set()
        self.wake = rcl_get_zero_initialized_guard_condition()
        self.taken = rmw_get_zero_initialized_serialized_message()
        self.written = rmw_get_zero_initialized_serialized_message()
        for k in range(3):
            for e in range(2):
                self.events[k][e] = rcl_get_zero_initialized_event()
                self.has_event[k][e] = False
        self.ready, self.stopping, self.owner = False, 0, -1
        self.events_read = 0
        self.pause_ns, self.said_ns, self.unsaid, self.errors = 0, -SAY_NS, 0, 0
        self.tracebacks = set()

    def __init__(self, size_t context, tuple inputs not None, size_t fix, slow, follow,
                 event, failed, tf=None):
        cdef int k, j, e
        cdef rcutils_allocator_t allocator = rcutils_get_default_allocator()
        if len(inputs) != 3:
            raise ValueError('Plane: the Odometry, Imu and NavSatFix inputs')
        self.context = <rcl_context_t*>context
        for k in range(3):
            sub, publishers = inputs[k]
            if not sub or not 0 < len(publishers) <= 3 or not all(publishers):
                raise ValueError('Plane: each input a subscription and 1 to 3 publishers')
            self.subs[k] = <const rcl_subscription_t*><size_t>sub
            self.n_pubs[k] = len(publishers)
            for j in range(self.n_pubs[k]):
                self.pubs[k][j] = <const rcl_publisher_t*><size_t>publishers[j]
        self.fix_pub = <const rcl_publisher_t*>fix
        self.tf_pub = NULL
        self.slow, self.follow, self.failed = slow, follow, failed
        self.event = event
        # From here on fini() frees what was made, should a step fail.
        self.ready = True
        cdef rcl_ret_t ret
        for k in range(3):
            for e in range(2):
                ret = rcl_subscription_event_init(&self.events[k][e], self.subs[k], EVENTS[e])
                if ret == RCL_RET_UNSUPPORTED:   # this rmw has no such event, as rclpy skips it
                    rcl_reset_error()
                    continue
                self.check(ret, 'rcl_subscription_event_init')
                self.has_event[k][e] = True
        self.check(rcl_guard_condition_init(&self.wake, self.context,
                                            rcl_guard_condition_get_default_options()),
                   'rcl_guard_condition_init')
        self.check(rcl_wait_set_init(&self.ws, 3, 1, 0, 0, 0, 0, self.context, allocator),
                   'rcl_wait_set_init')
        self.check(rmw_serialized_message_init(&self.taken, FIRST_CAPACITY, &allocator),
                   'rmw_serialized_message_init')
        self.check(rmw_serialized_message_init(&self.written, FIRST_CAPACITY, &allocator),
                   'rmw_serialized_message_init')
        self.use(follow())
        # Asked from start() on: the node makes its /tf publisher after the plane.
        self.tf = tf

    cdef int check(self, rcl_ret_t ret, str what) except -1:
        if ret != RCL_RET_OK:
            words = rcl_get_error_string().str.decode('utf-8', 'replace')
            rcl_reset_error()
            self.fini()
            raise RuntimeError(f'{what} failed: {words}')
        return 0

    def start(self):
        """Start the thread (once)."""
        if self.thread is not None or not self.ready:
            raise RuntimeError('Plane.start: already started, or not made')
        # The Stream as the node now is (its /tf publisher may be made after the plane).
        self.use(self.follow())
        self.thread = threading.Thread(target=self.run, name='frame_converter data plane',
                                       daemon=True)
        self.thread.start()

    def run(self):
        self.owner = threading.get_ident()
        with nogil:
            self.loop()
        # Stopped from its own Python (a slow message's), the thread frees what it used
        # once it no longer uses it; stop() from elsewhere joins first, then frees.
        if self.stopping:
            self.fini()

    @property
    def running(self):
        """Whether the thread runs (started, and neither stopped nor ended by itself)."""
        return self.thread is not None and self.thread.is_alive()

    def request_stop(self):
        """Make the thread end after the message it handles, without waiting for it.

        For callers that hold what the thread's Python may need (the context's shutdown
        callbacks run under the context's lock, which the failed() callback takes).
        """
        self.stopping = 1
        with nogil:
            pthread_mutex_lock(&self.lock)
            pthread_cond_broadcast(&self.thread_turn)
            pthread_mutex_unlock(&self.lock)
        if self.ready and rcl_trigger_guard_condition(&self.wake) != RCL_RET_OK:
            rcl_reset_error()   # then the wait ends within WAIT_NS

    def stop(self):
        """Stop the thread and wait for it; then free what rcl gave (idempotent).

        From the thread itself (a slow message's Python), it ends the thread after that
        message, which frees what it used on its way out.
        """
        self.request_stop()
        if self.thread is not None and self.thread.ident == threading.get_ident():
            return
        if self.thread is not None:
            self.thread.join()
        self.thread = None
        self.fini()

    cdef void fini(self) noexcept:
        # Nothing more can be done about a failure here (each fini takes a zero-initialized
        # entity too).
        cdef rcl_ret_t ret
        cdef int k, e
        if not self.ready:
            return
        self.ready = False
        for k in range(3):
            for e in range(2):
                if self.has_event[k][e]:
                    ret = rcl_event_fini(&self.events[k][e])
                    self.has_event[k][e] = False
        ret = rcl_wait_set_fini(&self.ws)
        ret = rcl_guard_condition_fini(&self.wake)
        ret = rmw_serialized_message_fini(&self.taken)
        ret = rmw_serialized_message_fini(&self.written)
        rcl_reset_error()

    def __dealloc__(self):
        self.stopping = 1
        self.fini()
        pthread_cond_destroy(&self.thread_turn)
        pthread_cond_destroy(&self.control_turn)
        pthread_mutex_destroy(&self.lock)

    # --- the control plane --------------------------------------------------------------

    def hold(self):
        """Wait until no message is being handled, and keep the next one waiting.

        The wait lasts one message at most: the thread takes none while a caller waits.
        From the plane's own thread (a slow message's Python), or again from the caller
        holding it, nothing to wait for.
        """
        cdef long me = threading.get_ident()
        if me == self.owner:
            return
        if self.held and me == self.holder:
            self.depth += 1
            return
        with nogil:
            pthread_mutex_lock(&self.lock)
            self.wanting += 1
            while self.busy or self.held:
                pthread_cond_wait(&self.control_turn, &self.lock)
            self.wanting -= 1
            self.held = True
            pthread_mutex_unlock(&self.lock)
        self.holder, self.depth = me, 1

    cdef int use(self, Stream stream) except -1:
        # A Stream with TF is direct only with a /tf publisher to publish on.
        cdef size_t tf_pub = 0
        if stream is not None and stream.tf_out and self.tf is not None:
            tf_pub = self.tf()
        self.tf_pub = <const rcl_publisher_t*>tf_pub
        self.stream = stream
        self.direct = stream is not None and (not stream.tf_out or tf_pub != 0)
        return 0

    def release(self, Stream stream):
        """Decide the next messages with `stream` (None: all by `slow`), and let them come."""
        self.use(stream)
        if threading.get_ident() == self.owner:
            return
        self.depth -= 1
        if self.depth > 0:
            return
        self.holder = 0
        with nogil:
            pthread_mutex_lock(&self.lock)
            self.held = False
            pthread_cond_broadcast(&self.control_turn)
            pthread_cond_broadcast(&self.thread_turn)
            pthread_mutex_unlock(&self.lock)

    # --- the thread ---------------------------------------------------------------------

    cdef bint take_turn(self) noexcept nogil:
        # The monitor for one message, after any control caller holding or waiting for it;
        # False where the thread is to stop instead.
        pthread_mutex_lock(&self.lock)
        while (self.held or self.wanting) and not self.stopping:
            pthread_cond_wait(&self.thread_turn, &self.lock)
        self.busy = not self.stopping
        pthread_mutex_unlock(&self.lock)
        return self.busy

    cdef void end_turn(self) noexcept nogil:
        pthread_mutex_lock(&self.lock)
        self.busy = False
        if self.wanting:
            pthread_cond_broadcast(&self.control_turn)
        pthread_mutex_unlock(&self.lock)

    cdef bint going(self) noexcept nogil:
        # Not stopped, and the context still up (a shutdown, whoever made it, ends the
        # thread: the node's handles may go with it).
        return not self.stopping and rcl_context_is_valid(self.context)

    cdef void loop(self) noexcept nogil:
        cdef size_t index
        cdef int k, any_taken
        cdef bint pending[3]
        cdef rcl_ret_t ret
        while self.going():
            ret = rcl_wait_set_clear(&self.ws)
            for k in range(3):
                if ret == RCL_RET_OK:
                    ret = rcl_wait_set_add_subscription(&self.ws, self.subs[k], &index)
            if ret == RCL_RET_OK:
                ret = rcl_wait_set_add_guard_condition(&self.ws, &self.wake, &index)
            if ret != RCL_RET_OK:
                if not self.error('rcl_wait_set_add_subscription', True):
                    return
                continue
            ret = rcl_wait(&self.ws, WAIT_NS)
            if not self.read_events():
                return
            if ret == RCL_RET_TIMEOUT:
                continue
            if ret != RCL_RET_OK:
                if not self.error('rcl_wait', True):
                    return
                continue
            for k in range(3):
                pending[k] = self.ws.subscriptions[k] != NULL
            # What each ready subscription holds, one message of each in turn: the order
            # the messages came in, as near as the inputs' queues tell.
            any_taken = 1
            while any_taken and self.going():
                any_taken = 0
                for k in range(3):
                    if not pending[k]:
                        continue
                    ret = rcl_take_serialized_message(self.subs[k], &self.taken, NULL, NULL)
                    if ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
                        pending[k] = False
                        continue
                    if ret != RCL_RET_OK:
                        pending[k] = False
                        if not self.error('rcl_take_serialized_message', True):
                            return
                        continue
                    self.pause_ns = 0
                    any_taken = 1
                    if not self.take_turn():
                        return
                    if not self.handle(k):
                        self.handle_slowly(k)
                    self.end_turn()

    cdef bint read_events(self) noexcept nogil:
        # Every input's events, once EVENTS_NS has passed since they were last read; whether
        # to go on.
        cdef int64_t ns = monotonic_ns()
        cdef int k, e
        if ns - self.events_read < EVENTS_NS:
            return True
        self.events_read = ns
        for k in range(3):
            for e in range(2):
                if self.has_event[k][e] and not self.take_event(k, e):
                    return False
        return True

    cdef bint take_event(self, int k, int e) noexcept nogil:
        # Input k's event e, to Python if it has news; whether to go on. (Read without a
        # wait, rmw gives the status as it is: a change of 0 is nothing new.)
        cdef rmw_requested_qos_incompatible_event_status_t status
        status.last_policy_kind = 0   # an incompatible type's status has the first two only
        status.total_count_change = 0
        cdef rcl_ret_t ret = rcl_take_event(&self.events[k][e], &status)
        if ret == RCL_RET_EVENT_TAKE_FAILED or (ret == RCL_RET_OK
                                                and status.total_count_change <= 0):
            return True
        if ret != RCL_RET_OK:
            return self.error('rcl_take_event', False)
        with gil:
            try:
                self.event(k, e, status.total_count, status.total_count_change,
                           status.last_policy_kind)
            except BaseException as exc:   # noqa: B902  (nothing may leave the thread)
                return self.say_exception('an event in Python', exc)
        return True

    cdef bint handle(self, int k) noexcept nogil:
        # The message just taken, of input k, converted and published in compiled code;
        # False where Python has to see it. Its NavSatFix `fix` goes first, then its /tf,
        # then the frame outputs, as on the rclpy path: whoever has an output finds the rest
        # done.
        cdef int kind = KINDS[k], j, code, published = 0
        cdef Header hdr
        cdef Py_ssize_t size = 0
        cdef Py_ssize_t sizes[3]
        cdef bint fixed = False, tf = False
        cdef const unsigned char* p = self.taken.buffer
        if not self.direct:
            return False
        code = self.stream.decide_cdr(kind, p, self.taken.buffer_length, &hdr)
        if code != C_OK or (kind == KIND_IMU and self.stream.missing):
            return False
        for j in range(self.stream.n_out):
            sizes[j] = self.stream.output_size(kind, j, p, &hdr)
            size = max(size, sizes[j])
        if kind == KIND_ODOMETRY and self.stream.tf_out:
            tf = True
            size = max(size, self.stream.tf_size())
        if not self.room(size):
            return False
        # The Odometry's NavSatFix counts as made, as the rclpy path counts it, whether or
        # not a `fix` publisher exists; a publish that fails is said, and what it would
        # have sent is not counted as published.
        if kind == KIND_ODOMETRY and self.stream.fix_out:
            size = self.stream.fix_size(p, &hdr)
            fixed = size != 0
            if fixed and self.fix_pub != NULL and self.room(size):
                self.stream.write_fix(p, &hdr, self.written.buffer)
                self.written.buffer_length = size
                fixed = self.publish(self.fix_pub)
        # Then /tf's eci -> earth at its stamp, as the rclpy path publishes it.
        if tf and not self.stopping:
            self.written.buffer_length = self.stream.tf_size()
            self.stream.write_tf(self.written.buffer)
            self.publish(self.tf_pub)
        for j in range(self.stream.n_out):
            if self.stopping:
                break
            self.written.buffer_length = sizes[j]
            self.stream.write_output(kind, j, p, &hdr, self.written.buffer)
            if self.publish(self.pubs[k][j]):
                published |= 1 << j
        self.stream.tally(kind, published, fixed)
        self.fast_messages += 1
        return True

    cdef bint room(self, Py_ssize_t size) noexcept nogil:
        # The outputs' buffer holds `size` bytes, grown if not.
        if <size_t>size <= self.written.buffer_capacity:
            return True
        return rmw_serialized_message_resize(&self.written, <size_t>size) == RCL_RET_OK

    cdef bint publish(self, const rcl_publisher_t* publisher) noexcept nogil:
        # Whether it was published; a failure is said, and stops the thread where failed()
        # says so (after a shutdown every publish fails: nothing more is tried).
        if rcl_publish_serialized_message(publisher, &self.written, NULL) == RCL_RET_OK:
            return True
        if not self.error('rcl_publish_serialized_message', False):
            self.stopping = 1
        return False

    cdef bint error(self, const char* what, bint pause) noexcept nogil:
        # An rcl error: said in Python at most once per SAY_NS (the others counted in the
        # next words), after a pause where the same call would fail again at once (the
        # wait, a take); whether to go on (failed() says, or the context when unsaid).
        cdef int64_t ns = monotonic_ns()
        cdef bint go_on
        self.errors += 1
        if ns - self.said_ns < SAY_NS:
            self.unsaid += 1
            rcl_reset_error()
            go_on = self.going()
        else:
            self.said_ns = ns
            with gil:
                words = rcl_get_error_string().str.decode('utf-8', 'replace')
                rcl_reset_error()
                if self.unsaid:
                    words += f' ({self.unsaid} more errors in the last second not said)'
                self.unsaid = 0
                try:
                    go_on = bool(self.failed(f'{what.decode()} failed: {words}'))
                except BaseException:   # noqa: B902  (nothing may leave the thread)
                    go_on = False
        if go_on and pause:
            self.pause()
        return go_on and self.going()

    cdef void pause(self) noexcept nogil:
        # The back-off before the next try, cut short by stop().
        cdef timespec until
        cdef int64_t ns
        self.pause_ns = FIRST_PAUSE_NS if self.pause_ns == 0 else min(2 * self.pause_ns,
                                                                       LAST_PAUSE_NS)
        clock_gettime(CLOCK_REALTIME, &until)
        ns = until.tv_nsec + self.pause_ns
        until.tv_sec += ns // 1000000000
        until.tv_nsec = ns % 1000000000
        pthread_mutex_lock(&self.lock)
        if not self.stopping:
            pthread_cond_timedwait(&self.thread_turn, &self.lock, &until)
        pthread_mutex_unlock(&self.lock)

    cdef bint say_exception(self, str where, BaseException exc):
        # An exception in the thread's Python, said with its traceback the first time it
        # comes from its place, in one line after that; whether to go on.
        tb = traceback.extract_tb(exc.__traceback__)
        last = tb[len(tb) - 1] if tb else None
        place = (type(exc), last.filename, last.lineno) if last else (type(exc),)
        if place in self.tracebacks:
            words = f'{where}: {exc!r} (again)'
        else:
            self.tracebacks.add(place)
            words = f'{where}: ' + ''.join(traceback.format_exception(exc)).rstrip()
        try:
            return bool(self.failed(words))
        except BaseException:   # noqa: B902  (nothing may leave the thread)
            return False

    cdef void handle_slowly(self, int k) noexcept nogil:
        with gil:
            self.slow_messages += 1
            data = PyBytes_FromStringAndSize(<const char*>self.taken.buffer,
                                             self.taken.buffer_length)
            try:
                self.slow(k, data)
            except BaseException as exc:   # noqa: B902  (nothing may leave the thread)
                if not self.say_exception('a message in Python', exc):
                    self.stopping = 1
            finally:
                # Whatever the message did, the next is decided by the pipeline's state.
                try:
                    self.use(self.follow())
                except BaseException as exc:   # noqa: B902
                    self.use(None)
                    if not self.say_exception('the Stream after a message', exc):
                        self.stopping = 1
