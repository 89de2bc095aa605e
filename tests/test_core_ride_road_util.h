/*
 * test_core_ride_road_util.h - the roads the vehicle tests drive on, each stated in one line:
 * ride_road_defaults of the type with the parameters that make it (MODEL 2.4), the rest as
 * the defaults leave them.
 */
#ifndef TEST_CORE_RIDE_ROAD_UTIL_H
#define TEST_CORE_RIDE_ROAD_UTIL_H

#include "ride.h"

/* ride_road_defaults of type, driven at speed (m/s). */
static inline struct ride_road t_road(int type, double speed)
{
  struct ride_road r;
  ride_road_defaults(&r, type);
  r.speed = speed;
  return r;
}

/* A sine road z = amplitude sin(2 pi x / wavelength) (m, m) driven at speed (m/s). */
static inline struct ride_road t_sine_road(double amplitude, double wavelength, double speed)
{
  struct ride_road r = t_road(RIDE_ROAD_SINE, speed);
  r.amplitude = amplitude;
  r.wavelength = wavelength;
  return r;
}

/* A bump of height (m) and length (m) starting at x0 (m), driven at speed (m/s). */
static inline struct ride_road t_bump_road(double height, double length, double x0, double speed)
{
  struct ride_road r = t_road(RIDE_ROAD_BUMP, speed);
  r.height = height;
  r.length = length;
  r.x0 = x0;
  return r;
}

/* A profile road: n points (x[i], z[i]) (m), linear between them, driven at speed (m/s); x
 * and z are borrowed (they must outlive the road). */
static inline struct ride_road t_profile_road(const double *x, const double *z, int n,
                                              double speed)
{
  struct ride_road r = t_road(RIDE_ROAD_PROFILE, speed);
  r.x = x;
  r.z = z;
  r.n = n;
  return r;
}

#endif
