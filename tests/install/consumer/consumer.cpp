// The C header used from C++ (extern "C", no warnings).
#include <rectify/rectify.h>

#include <cstdio>

int main()
{
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    rectify_controller ctl;
    const rectify_error e = rectify_init(&ctl, &cfg); // no callback: must be refused
    std::printf("C++ consumer: %s\n", rectify_strerror(e));
    return e == RECTIFY_E_CONFIG_KINEMATICS ? 0 : 1;
}
