# Types for the optional compiled build of plant.py (Cython reads this beside the .py; the
# pure-Python build ignores it).  They make the substep loop a C loop on C doubles: the same
# IEEE operations in the same order as in Python (compile with -ffp-contract=off).

cimport cython

cdef double _PI, _TOL, _REST

@cython.locals(p=cython.double)
cpdef (double, bint) solve_one_contact(double v, double w, double c)

@cython.locals(det=cython.double, p1=cython.double, p2=cython.double, q1=cython.double,
               q2=cython.double, s1=cython.double, s2=cython.double)
cpdef (double, double, bint, bint) solve_two_contacts(double v1, double v2, double A, double B,
                                                      double c1, double c2)

@cython.locals(_k=cython.int, half_gyro=cython.double,
               du_drive=cython.double, Fm=cython.double, muN_h=cython.double,
               ck1=cython.double, cs1=cython.double, ck2=cython.double, cs2=cython.double,
               roll=cython.bint, cr=cython.double, rest=cython.double,
               target=cython.double, limit=cython.double,
               t=cython.double, tt=cython.double, d=cython.double, c=cython.double,
               s=cython.double, pu=cython.double, po=cython.double,
               v1=cython.double, v2=cython.double, c1=cython.double, c2=cython.double,
               p1=cython.double, p2=cython.double, w1=cython.double, w2=cython.double,
               w=cython.double, dth=cython.double, dth2=cython.double, sinc=cython.double,
               cosc=cython.double, bx=cython.double, by=cython.double, ct=cython.double,
               st=cython.double)
cpdef tuple substeps(int n, double h, double x, double y, double th, double u, double om,
                     bint stuck_l, bint stuck_r, double F, bint dc, double drive_force,
                     double lag, double inv_v0, bint brake_left, bint brake_right, bint timed,
                     bint pend_l, double wait_l, bint pend_r, double wait_r, bint cmd_l,
                     bint cmd_r, double eps, double F_max, double m, double Ia, double sm,
                     double sI, double b, double alpha, double gyro, double N, double mu_k1,
                     double mu_s1, double mu_k2, double mu_s2, double c_roll, double A, double B)


# The plant an extension type: its state and constants C fields, handed to substeps as C values.
cdef class Plant:
    cdef public object params
    cdef public double x, y, theta, u, omega, drive_force, time
    cdef public bint stuck_left, stuck_right
    cdef public list brake_state
    # (the constants readable from Python, as on the Python class)
    cdef readonly list _brake_command, _brake_wait
    cdef readonly double _m, _Ia, _sm, _sI, _b, _alpha, _N, _gyro, _A, _B
    cdef readonly bint _ideal_motor, _ideal_brakes
    cdef readonly tuple _mu1, _mu2
    cdef readonly object _stuck_force
