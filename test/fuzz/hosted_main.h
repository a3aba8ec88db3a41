/* Force-included (-include) into a C++ process's sources built for
 * fuzz_lcm_handlers, where main is renamed auv_main_<process>: declared
 * extern "C" first, the renamed main keeps C linkage, so the harness (C) can
 * call it. */
#ifdef __cplusplus
extern "C" int main(int argc, char **argv);
#endif
