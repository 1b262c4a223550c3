/* The benchmark's floor below rclpy: a relay written in C on rcl, with the node's topics and
 * QoS, passing the serialized bytes of each message on to as many publishers as the node has.
 *
 * It subscribes to ecef/odom (reliable, keep last DEPTH, volatile) and ecef/imu (the sensor
 * data profile, best effort, unless --imu-reliable), as frame_converter and bench/relay.py
 * do, and publishes each message it takes, unchanged, on <output>/odom or <output>/imu
 * (reliable, keep last OUT_DEPTH) for every output. One thread: rcl_wait on both
 * subscriptions, then every message each holds taken serialized into one buffer that rmw
 * grows as needed, and published from it. Names are resolved by rcl with the command line's
 * --ros-args (`-r __ns:=/ns` puts it in a namespace, as the bench does for every target).
 *
 * Run: c_relay [--outputs eci,ned] [--depth N] [--out-depth N] [--imu-reliable]
 *      [--ros-args ...]
 * It prints "ready" once its entities exist, and stops cleanly on SIGINT or SIGTERM.
 */

#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <rcl/error_handling.h>
#include <rcl/rcl.h>
#include <rcutils/allocator.h>
#include <rmw/qos_profiles.h>
#include <rmw/serialized_message.h>
#include <rosidl_runtime_c/message_type_support_struct.h>
#include <nav_msgs/msg/odometry.h>
#include <sensor_msgs/msg/imu.h>

#define MAX_OUTPUTS 3
#define TOPIC_LEN 64

static volatile sig_atomic_t stop = 0;

static void on_signal(int signum) {
  (void)signum;
  stop = 1;
}

static int check(rcl_ret_t ret, const char* what) {
  if (ret != RCL_RET_OK) {
    fprintf(stderr, "c_relay: %s failed: %s\n", what, rcl_get_error_string().str);
    rcl_reset_error();
    return 1;
  }
  return 0;
}

/* A teardown step's result: nothing more can be done about a failure there. */
static void quietly(rcl_ret_t ret) {
  (void)ret;
}

typedef struct {
  rcl_subscription_t sub;
  rcl_publisher_t pubs[MAX_OUTPUTS];
  int n_pubs;
} Kind;

static int make_kind(Kind* kind, rcl_node_t* node, const rosidl_message_type_support_t* ts,
                     const char* input, const char* suffix, char outputs[][TOPIC_LEN],
                     int n_outputs, rmw_qos_profile_t in_qos, rmw_qos_profile_t out_qos) {
  rcl_subscription_options_t sub_options = rcl_subscription_get_default_options();
  sub_options.qos = in_qos;
  kind->sub = rcl_get_zero_initialized_subscription();
  if (check(rcl_subscription_init(&kind->sub, node, ts, input, &sub_options),
            "rcl_subscription_init")) {
    return 1;
  }
  kind->n_pubs = 0;
  for (int k = 0; k < n_outputs; ++k) {
    char topic[2 * TOPIC_LEN];
    snprintf(topic, sizeof(topic), "%s/%s", outputs[k], suffix);
    rcl_publisher_options_t pub_options = rcl_publisher_get_default_options();
    pub_options.qos = out_qos;
    kind->pubs[k] = rcl_get_zero_initialized_publisher();
    if (check(rcl_publisher_init(&kind->pubs[k], node, ts, topic, &pub_options),
              "rcl_publisher_init")) {
      return 1;
    }
    kind->n_pubs = k + 1;
  }
  return 0;
}

static void fini_kind(Kind* kind, rcl_node_t* node) {
  for (int k = 0; k < kind->n_pubs; ++k) {
    quietly(rcl_publisher_fini(&kind->pubs[k], node));
  }
  quietly(rcl_subscription_fini(&kind->sub, node));
}

/* Take every message the subscription holds and publish each; 1 on an error. */
static int relay(Kind* kind, rcl_serialized_message_t* msg, unsigned long* count) {
  for (;;) {
    rcl_ret_t ret = rcl_take_serialized_message(&kind->sub, msg, NULL, NULL);
    if (ret == RCL_RET_SUBSCRIPTION_TAKE_FAILED) {
      return 0;
    }
    if (check(ret, "rcl_take_serialized_message")) {
      return 1;
    }
    for (int k = 0; k < kind->n_pubs; ++k) {
      if (check(rcl_publish_serialized_message(&kind->pubs[k], msg, NULL),
                "rcl_publish_serialized_message")) {
        return 1;
      }
    }
    ++*count;
  }
}

int main(int argc, char** argv) {
  char outputs[MAX_OUTPUTS][TOPIC_LEN];
  int n_outputs = 0;
  size_t depth = 100, out_depth = 10;
  int imu_reliable = 0, ros_at = argc;
  const char* list = "eci,ned";
  for (int k = 1; k < argc; ++k) {
    if (strcmp(argv[k], "--ros-args") == 0) {
      ros_at = k;
      break;
    } else if (strcmp(argv[k], "--outputs") == 0 && k + 1 < argc) {
      list = argv[++k];
    } else if (strcmp(argv[k], "--depth") == 0 && k + 1 < argc) {
      depth = strtoul(argv[++k], NULL, 10);
    } else if (strcmp(argv[k], "--out-depth") == 0 && k + 1 < argc) {
      out_depth = strtoul(argv[++k], NULL, 10);
    } else if (strcmp(argv[k], "--imu-reliable") == 0) {
      imu_reliable = 1;
    } else {
      fprintf(stderr, "c_relay: unknown argument %s\n", argv[k]);
      return 2;
    }
  }
  for (const char* p = list; *p && n_outputs < MAX_OUTPUTS;) {
    size_t n = strcspn(p, ",");
    if (n == 0 || n >= TOPIC_LEN) {
      fprintf(stderr, "c_relay: bad --outputs %s\n", list);
      return 2;
    }
    memcpy(outputs[n_outputs], p, n);
    outputs[n_outputs++][n] = '\0';
    p += n + (p[n] == ',');
  }

  rcl_allocator_t allocator = rcutils_get_default_allocator();
  rcl_init_options_t init_options = rcl_get_zero_initialized_init_options();
  rcl_context_t context = rcl_get_zero_initialized_context();
  rcl_node_t node = rcl_get_zero_initialized_node();
  rcl_wait_set_t wait_set = rcl_get_zero_initialized_wait_set();
  rcl_serialized_message_t msg = rmw_get_zero_initialized_serialized_message();
  Kind odom = {0}, imu = {0};
  int status = 1;
  unsigned long count = 0;

  /* rcl gets the program name and the --ros-args part of the command line. */
  int rcl_argc = 1 + (argc - ros_at);
  const char** rcl_argv = malloc(sizeof(char*) * (size_t)rcl_argc);
  rcl_argv[0] = argv[0];
  for (int k = ros_at; k < argc; ++k) {
    rcl_argv[1 + k - ros_at] = argv[k];
  }
  if (check(rcl_init_options_init(&init_options, allocator), "rcl_init_options_init") ||
      check(rcl_init(rcl_argc, rcl_argv, &init_options, &context), "rcl_init")) {
    goto done;
  }
  rcl_node_options_t node_options = rcl_node_get_default_options();
  if (check(rcl_node_init(&node, "c_relay", "", &context, &node_options), "rcl_node_init")) {
    goto done;
  }
  /* The node's QoS (frame_converter.qos): reliable inputs and outputs, a sensor-data Imu. */
  rmw_qos_profile_t odom_in = rmw_qos_profile_default;
  odom_in.depth = depth;
  rmw_qos_profile_t imu_in = rmw_qos_profile_sensor_data;
  imu_in.depth = depth;
  if (imu_reliable) {
    imu_in.reliability = RMW_QOS_POLICY_RELIABILITY_RELIABLE;
  }
  rmw_qos_profile_t out = rmw_qos_profile_default;
  out.depth = out_depth;
  if (make_kind(&odom, &node, ROSIDL_GET_MSG_TYPE_SUPPORT(nav_msgs, msg, Odometry),
                "ecef/odom", "odom", outputs, n_outputs, odom_in, out) ||
      make_kind(&imu, &node, ROSIDL_GET_MSG_TYPE_SUPPORT(sensor_msgs, msg, Imu),
                "ecef/imu", "imu", outputs, n_outputs, imu_in, out)) {
    goto done;
  }
  if (check(rcl_wait_set_init(&wait_set, 2, 0, 0, 0, 0, 0, &context, allocator),
            "rcl_wait_set_init") ||
      check(rmw_serialized_message_init(&msg, 1024, &allocator),
            "rmw_serialized_message_init")) {
    goto done;
  }
  signal(SIGINT, on_signal);
  signal(SIGTERM, on_signal);
  printf("ready\n");
  fflush(stdout);
  while (!stop) {
    size_t odom_at, imu_at;
    if (check(rcl_wait_set_clear(&wait_set), "rcl_wait_set_clear") ||
        check(rcl_wait_set_add_subscription(&wait_set, &odom.sub, &odom_at),
              "rcl_wait_set_add_subscription") ||
        check(rcl_wait_set_add_subscription(&wait_set, &imu.sub, &imu_at),
              "rcl_wait_set_add_subscription")) {
      goto done;
    }
    /* A bounded wait, so that a stop signal is seen within 100 ms. */
    rcl_ret_t ret = rcl_wait(&wait_set, RCL_MS_TO_NS(100));
    if (ret == RCL_RET_TIMEOUT) {
      continue;
    }
    if (check(ret, "rcl_wait")) {
      goto done;
    }
    if ((wait_set.subscriptions[odom_at] && relay(&odom, &msg, &count)) ||
        (wait_set.subscriptions[imu_at] && relay(&imu, &msg, &count))) {
      goto done;
    }
  }
  status = 0;
done:
  fprintf(stderr, "c_relay: %lu messages relayed\n", count);
  quietly(rmw_serialized_message_fini(&msg));
  quietly(rcl_wait_set_fini(&wait_set));
  fini_kind(&imu, &node);
  fini_kind(&odom, &node);
  quietly(rcl_node_fini(&node));
  if (rcl_context_is_valid(&context)) {
    quietly(rcl_shutdown(&context));
  }
  quietly(rcl_context_fini(&context));
  quietly(rcl_init_options_fini(&init_options));
  free(rcl_argv);
  return status;
}
