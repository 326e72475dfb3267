// Fused Hooke spring-dashpot + Coulomb-limited tangential spring over a dense
// neighbour array: the pair block of foulingjax.dem.engine.make_force_fn, as one
// XLA FFI custom call on the CPU (forward only; gradients go through the pure-JAX
// kernel, see foulingjax/dem/native.py).
//
// Why hand-written: XLA-CPU evaluates the (N, K) contact law as a chain of fused
// loops that materialise ~20 (N, K) intermediates per step; at 10^4 spheres that costs
// ~4 ms per force evaluation, against ~0.1 ms for the same arithmetic done per pair in
// registers. The formulas are exactly those of foulingjax.dem.contacts.contact_force
// (law "hooke") and tangential_spring3 (Amir Hosseini & Tahmasebi 2023, eqs 4-5), pair for pair, in the same
// order; tests/test_dem_native.py checks the two agree to rounding.
//
// params (buffer, same float type): kn, e (restitution), mu, kt_ratio, ct_ratio, dt,
// Lx, Ly, Lz (L <= 0: that axis is not periodic). c_n = 2 zeta sqrt(m_eff k_n),
// zeta = -ln e / sqrt(pi^2 + ln^2 e) (interactions.contact.hooke_damping_from_restitution).
#include <cmath>
#include <cstdint>
#include <vector>

#include "xla/ffi/api/ffi.h"

namespace ffi = xla::ffi;

template <ffi::DataType T>
static ffi::Error HookePairs(ffi::Buffer<T> pos, ffi::Buffer<T> vel, ffi::Buffer<T> omg,
                             ffi::Buffer<ffi::S32> idx, ffi::Buffer<T> hist,
                             ffi::Buffer<ffi::PRED> touch_in, ffi::Buffer<T> radius, ffi::Buffer<T> mass,
                             ffi::Buffer<ffi::PRED> active, ffi::Buffer<ffi::PRED> fixed,
                             ffi::Buffer<T> params, int64_t friction_on,
                             ffi::ResultBuffer<T> force, ffi::ResultBuffer<T> torque,
                             ffi::ResultBuffer<T> hist_out, ffi::ResultBuffer<ffi::PRED> touch_out) {
  using F = ffi::NativeType<T>;
  const auto dims = idx.dimensions();
  if (dims.size() != 2) return ffi::Error::InvalidArgument("idx must be (N, K)");
  const int64_t n = dims[0], K = dims[1];
  // every buffer is read or written by index: refuse any shape that would take an index
  // out of its bounds (a heap write there corrupts memory far from the cause)
  if (pos.element_count() != 3 * n || vel.element_count() != 3 * n || omg.element_count() != 3 * n ||
      hist.element_count() != 3 * n * K || touch_in.element_count() != n * K ||
      radius.element_count() != n || mass.element_count() != n || active.element_count() != n ||
      fixed.element_count() != n || params.element_count() < 9 ||
      force->element_count() != 3 * n || torque->element_count() != 3 * n ||
      hist_out->element_count() != 3 * n * K || touch_out->element_count() != n * K)
    return ffi::Error::InvalidArgument("hooke_pairs: buffer shapes do not match idx (N, K)");
  for (int64_t q = 0; q < n * K; ++q)
    if (idx.typed_data()[q] < 0 || idx.typed_data()[q] > n)
      return ffi::Error::InvalidArgument("hooke_pairs: a neighbour index is outside [0, N]");
  const F* P = pos.typed_data();
  const F* V = vel.typed_data();
  const F* W = omg.typed_data();
  const int32_t* I = idx.typed_data();
  const F* H = hist.typed_data();
  const bool* Ci = touch_in.typed_data();
  const F* R = radius.typed_data();
  const F* M = mass.typed_data();
  const bool* A = active.typed_data();
  const bool* X = fixed.typed_data();
  const F* prm = params.typed_data();
  const F le = std::log(prm[1]);
  const F zeta = -le / std::sqrt(F(M_PI) * F(M_PI) + le * le);
  const F kn = prm[0], mu = prm[2], kt = prm[3] * prm[0], ctr = prm[4], dt = prm[5];
  const F L[3] = {prm[6], prm[7], prm[8]};
  F* Fo = force->typed_data();
  F* To = torque->typed_data();
  F* Ho = hist_out->typed_data();
  bool* Co = touch_out->typed_data();
  const int64_t nk = n * K;
  const bool fr = friction_on != 0;

  // minimum image d - L floor(d / L + 1/2), with 1/L precomputed (differs from the
  // JAX kernel's division only for pairs half a box apart, far outside any cutoff)
  F iL[3];
  for (int c = 0; c < 3; ++c) iL[c] = L[c] > F(0) ? F(1) / L[c] : F(0);

  // Half list (Newton's third law): the dense list holds every pair twice, (i, j) in
  // row i and (j, i) in row j, and the two are exact mirror images in the JAX kernel
  // (F_ji = -F_ij, xi_ji = -xi_ij, the torque on j is R_j / R_i times that on i). Here
  // each pair is evaluated once, from the row of its smaller index, and written to both
  // slots; the other slot is found by a scan of the partner's row, done only for pairs
  // in contact or just separated. The engine's lists are symmetric by construction
  // (same distance test both ways); a list truncated by overflow is rebuilt anyway.
  for (int64_t q = 0; q < 3 * n; ++q) { Fo[q] = 0; To[q] = 0; }
  // reach of the separating-pair window: gap < v_n dt <= (|v_i| + |v_j|) dt <= 2 vmax dt,
  // so pairs farther apart are rejected on d^2 alone, before the partner's velocity is
  // loaded (that load, for every listed pair, cost ~20 % of a step at 10^4 spheres)
  F vmax2 = 0;
  for (int64_t q = 0; q < n; ++q) {
    const F v2 = V[3 * q] * V[3 * q] + V[3 * q + 1] * V[3 * q + 1] + V[3 * q + 2] * V[3 * q + 2];
    if (v2 > vmax2) vmax2 = v2;
  }
  const F reach = F(2) * std::sqrt(vmax2) * dt;
  auto mirror = [&](int64_t j, int64_t i) -> int64_t {
    for (int64_t k2 = 0; k2 < K; ++k2)
      if (I[j * K + k2] == i) return j * K + k2;
    return -1;
  };
  for (int64_t i = 0; i < n; ++i) {
    F fx = 0, fy = 0, fz = 0, tx = 0, ty = 0, tz = 0;
    const F ri = R[i], mi = M[i];
    const F pix = P[3 * i], piy = P[3 * i + 1], piz = P[3 * i + 2];
    const bool ai = A[i], xi = X[i];
    for (int64_t k = 0; k < K; ++k) {
      const int64_t s = i * K + k;
      const int32_t jj = I[s];
      if (jj < n && jj < i) continue;  // evaluated from row jj
      const bool valid = jj < n && ai && A[jj] && !(xi && X[jj]);
      F dx = 0, dy = 0, dz = 0, d2 = 0, rj = 0;
      bool contact = false;
      if (valid) {
        dx = pix - P[3 * jj]; dy = piy - P[3 * jj + 1]; dz = piz - P[3 * jj + 2];
        if (iL[0] > F(0)) dx -= L[0] * std::floor(dx * iL[0] + F(0.5));
        if (iL[1] > F(0)) dy -= L[1] * std::floor(dy * iL[1] + F(0.5));
        if (iL[2] > F(0)) dz -= L[2] * std::floor(dz * iL[2] + F(0.5));
        d2 = dx * dx + dy * dy + dz * dz;
        rj = R[jj];
        const F rs = ri + rj;
        contact = d2 < rs * rs;  // overlap delta = R_i + R_j - d > 0
        if (!contact && d2 < (rs + reach) * (rs + reach)) {
          // engaged after separation (contacts.contact_force): a separating pair within
          // one step of travel of contact, w = 1 + delta / (v_n dt) > 0, keeps its
          // partial dashpot and its spring; w > 0 needs v_n > 0 and d - rs < v_n dt,
          // hence d^2 - rs^2 < 2 (dr . dv) dt, a cheap necessary test before the sqrt
          const F rv = dx * (V[3 * i] - V[3 * jj]) + dy * (V[3 * i + 1] - V[3 * jj + 1]) +
                       dz * (V[3 * i + 2] - V[3 * jj + 2]);
          if (rv > F(0) && d2 - rs * rs < F(2) * rv * dt) {
            const F dd = std::sqrt(d2);
            contact = F(1) + (rs - dd) / (rv / dd * dt) > F(0);
          }
        }
      }
      // hist_out and touch_out alias hist and touch_in (input_output_aliases): they
      // already hold the old values, so a slot is written only where it changes. A
      // slot that was not touching holds a zero spring (the JAX kernel zeroes it and
      // remap_history carries spring and flag together), so most slots cost two reads.
      const bool was = Ci[s];
      if (!contact) {  // not engaged: no force; the spring is reset (friction) or carried (none)
        if (was) {
          Co[s] = false;
          if (fr) { Ho[s] = 0; Ho[nk + s] = 0; Ho[2 * nk + s] = 0; }
          const int64_t m = jj < n ? mirror(jj, i) : -1;
          if (m >= 0) {
            Co[m] = false;
            if (fr) { Ho[m] = 0; Ho[nk + m] = 0; Ho[2 * nk + m] = 0; }
          }
        }
        continue;
      }
      const int64_t j = jj;
      const int64_t m = mirror(j, i);
      Co[s] = true;
      if (m >= 0) Co[m] = true;
      const F d = std::sqrt(d2 > F(0) ? d2 : F(1));
      const F delta = ri + rj - d;
      const F inv_d = F(1) / d;
      const F nx = dx * inv_d, ny = dy * inv_d, nz = dz * inv_d;
      const F meff = F(1) / (F(1) / mi + F(1) / M[j]);
      F vx = V[3 * i] - V[3 * j], vy = V[3 * i + 1] - V[3 * j + 1], vz = V[3 * i + 2] - V[3 * j + 2];
      if (fr) {
        const F wx = ri * W[3 * i] + rj * W[3 * j];
        const F wy = ri * W[3 * i + 1] + rj * W[3 * j + 1];
        const F wz = ri * W[3 * i + 2] + rj * W[3 * j + 2];
        vx -= wy * nz - wz * ny;
        vy -= wz * nx - wx * nz;
        vz -= wx * ny - wy * nx;
      }
      const F vn = vx * nx + vy * ny + vz * nz;
      const F cn = F(2) * zeta * std::sqrt(meff * kn);
      // dashpot weight (contacts.contact_force): the fraction of the last step in
      // contact, clip(delta / (|v_n| dt) + [separating], 0, 1)
      const F travel = std::fabs(vn) * dt;
      F w = travel > F(0) ? delta / travel + (vn > F(0) ? F(1) : F(0)) : F(delta > F(0));
      if (w > F(1)) w = F(1);
      if (w < F(0)) w = F(0);
      const F fn = (delta > F(0) ? kn * delta : F(0)) + w * cn * (-vn);
      F px = fn * nx, py = fn * ny, pz = fn * nz;  // force on i from this pair
      if (fr) {
        const F vtx = vx - vn * nx, vty = vy - vn * ny, vtz = vz - vn * nz;
        const F hx = H[s], hy = H[nk + s], hz = H[2 * nk + s];
        const F hn = hx * nx + hy * ny + hz * nz;
        F xx = hx - hn * nx, xy = hy - hn * ny, xz = hz - hn * nz;
        const F lo2 = hx * hx + hy * hy + hz * hz;
        const F ln2 = xx * xx + xy * xy + xz * xz;
        const F ratio = std::sqrt(ln2 > F(0) ? lo2 / ln2 : F(1));
        xx *= ratio; xy *= ratio; xz *= ratio;
        const F ct = ctr * cn;
        xx += dt * vtx; xy += dt * vty; xz += dt * vtz;
        F gx = -kt * xx - ct * vtx, gy = -kt * xy - ct * vty, gz = -kt * xz - ct * vtz;
        const F g2 = gx * gx + gy * gy + gz * gz;
        const F g = std::sqrt(g2 > F(0) ? g2 : F(1));
        const F limit = mu * std::fabs(fn);
        if (g > limit) {
          const F sc = limit / g;
          gx *= sc; gy *= sc; gz *= sc;
          const F ik = F(-1) / kt;
          xx = ik * (gx + ct * vtx); xy = ik * (gy + ct * vty); xz = ik * (gz + ct * vtz);
        }
        Ho[s] = xx; Ho[nk + s] = xy; Ho[2 * nk + s] = xz;
        if (m >= 0) { Ho[m] = -xx; Ho[nk + m] = -xy; Ho[2 * nk + m] = -xz; }
        px += gx; py += gy; pz += gz;
        // torque on i = (-R_i n) x f_t; on j = (-R_j (-n)) x (-f_t) = -R_j n x f_t
        const F cx = ny * gz - nz * gy, cy = nz * gx - nx * gz, cz = nx * gy - ny * gx;
        tx -= ri * cx; ty -= ri * cy; tz -= ri * cz;
        if (m >= 0) { To[3 * j] -= rj * cx; To[3 * j + 1] -= rj * cy; To[3 * j + 2] -= rj * cz; }
      }
      fx += px; fy += py; fz += pz;
      if (m >= 0) { Fo[3 * j] -= px; Fo[3 * j + 1] -= py; Fo[3 * j + 2] -= pz; }
    }
    Fo[3 * i] += fx; Fo[3 * i + 1] += fy; Fo[3 * i + 2] += fz;
    To[3 * i] += tx; To[3 * i + 1] += ty; To[3 * i + 2] += tz;
  }
  return ffi::Error::Success();
}

#define FJ_BIND(T)                                  \
  ffi::Ffi::Bind()                                  \
      .Arg<ffi::Buffer<T>>()                        \
      .Arg<ffi::Buffer<T>>()                        \
      .Arg<ffi::Buffer<T>>()                        \
      .Arg<ffi::Buffer<ffi::S32>>()                 \
      .Arg<ffi::Buffer<T>>()                        \
      .Arg<ffi::Buffer<ffi::PRED>>()                \
      .Arg<ffi::Buffer<T>>()                        \
      .Arg<ffi::Buffer<T>>()                        \
      .Arg<ffi::Buffer<ffi::PRED>>()                \
      .Arg<ffi::Buffer<ffi::PRED>>()                \
      .Arg<ffi::Buffer<T>>()                        \
      .Attr<int64_t>("friction_on")                 \
      .Ret<ffi::Buffer<T>>()                        \
      .Ret<ffi::Buffer<T>>()                        \
      .Ret<ffi::Buffer<T>>()                        \
      .Ret<ffi::Buffer<ffi::PRED>>()

XLA_FFI_DEFINE_HANDLER_SYMBOL(FjHookePairsF32, HookePairs<ffi::F32>, FJ_BIND(ffi::F32));
XLA_FFI_DEFINE_HANDLER_SYMBOL(FjHookePairsF64, HookePairs<ffi::F64>, FJ_BIND(ffi::F64));

// Dense neighbour ids from a cell list (the same ids in the same order as
// foulingjax.dem.engine._sorted_build: candidates by cell offset in itertools.product
// order, then by particle index within a cell). params: Lx, Ly, Lz, rc (all axes
// periodic, at least 3 cells per axis). idx (N, K) out, padded with N; count () out:
// the largest number of neighbours any particle has (> K means overflow: the caller
// reallocates; no pair is silently dropped).
template <ffi::DataType T>
static ffi::Error CellNeighbors(ffi::Buffer<T> pos, ffi::Buffer<T> params, int64_t ncx, int64_t ncy,
                                int64_t ncz, ffi::ResultBuffer<ffi::S32> idx,
                                ffi::ResultBuffer<ffi::S32> count) {
  using F = ffi::NativeType<T>;
  const auto dims = idx->dimensions();
  const int64_t n = dims[0], K = dims[1];
  if (pos.element_count() != 3 * n || params.element_count() < 4 || count->element_count() != 1)
    return ffi::Error::InvalidArgument("cell_neighbors: buffer shapes do not match idx (N, K)");
  const F* P = pos.typed_data();
  const F* prm = params.typed_data();
  const F L[3] = {prm[0], prm[1], prm[2]};
  const F rc2 = prm[3] * prm[3];
  const F iL[3] = {F(1) / L[0], F(1) / L[1], F(1) / L[2]};
  const int64_t nc[3] = {ncx, ncy, ncz};
  if (ncx < 3 || ncy < 3 || ncz < 3) return ffi::Error::InvalidArgument("need >= 3 cells per axis");
  const int64_t ncell = ncx * ncy * ncz;
  std::vector<int32_t> cell(n), start(ncell + 1, 0), order(n);
  std::vector<int32_t> cix(3 * n);
  for (int64_t i = 0; i < n; ++i) {
    int64_t c3[3];
    for (int c = 0; c < 3; ++c) {
      const F cs = L[c] / F(nc[c]);
      int64_t q = static_cast<int64_t>(std::floor(P[3 * i + c] / cs));
      q %= nc[c];  // once per particle and axis
      if (q < 0) q += nc[c];
      c3[c] = q;
      cix[3 * i + c] = static_cast<int32_t>(q);
    }
    cell[i] = static_cast<int32_t>((c3[0] * ncy + c3[1]) * ncz + c3[2]);
    start[cell[i] + 1]++;
  }
  for (int64_t c = 0; c < ncell; ++c) start[c + 1] += start[c];
  {
    std::vector<int32_t> fill(start.begin(), start.end() - 1);
    for (int64_t i = 0; i < n; ++i) order[fill[cell[i]]++] = static_cast<int32_t>(i);  // stable
  }
  int32_t* I = idx->typed_data();
  int32_t most = 0;
  for (int64_t i = 0; i < n; ++i) {
    int32_t cnt = 0;
    const F px = P[3 * i], py = P[3 * i + 1], pz = P[3 * i + 2];
    // neighbouring cell indices, wrapped without integer division (27 x 3 per particle)
    int64_t wx[3], wy[3], wz[3];
    for (int o = -1; o <= 1; ++o) {
      int64_t a = cix[3 * i] + o, b = cix[3 * i + 1] + o, c = cix[3 * i + 2] + o;
      wx[o + 1] = a < 0 ? a + ncx : (a >= ncx ? a - ncx : a);
      wy[o + 1] = b < 0 ? b + ncy : (b >= ncy ? b - ncy : b);
      wz[o + 1] = c < 0 ? c + ncz : (c >= ncz ? c - ncz : c);
    }
    for (int ox = 0; ox < 3; ++ox)
      for (int oy = 0; oy < 3; ++oy)
        for (int oz = 0; oz < 3; ++oz) {
          const int64_t c = (wx[ox] * ncy + wy[oy]) * ncz + wz[oz];
          for (int32_t q = start[c]; q < start[c + 1]; ++q) {
            const int32_t j = order[q];
            if (j == i) continue;
            F dx = px - P[3 * j], dy = py - P[3 * j + 1], dz = pz - P[3 * j + 2];
            dx -= L[0] * std::floor(dx * iL[0] + F(0.5));
            dy -= L[1] * std::floor(dy * iL[1] + F(0.5));
            dz -= L[2] * std::floor(dz * iL[2] + F(0.5));
            if (dx * dx + dy * dy + dz * dz < rc2) {
              if (cnt < K) I[i * K + cnt] = j;
              ++cnt;
            }
          }
        }
    for (int64_t k = cnt; k < K; ++k) I[i * K + k] = static_cast<int32_t>(n);
    if (cnt > most) most = cnt;
  }
  *count->typed_data() = most;
  return ffi::Error::Success();
}

#define FJ_BIND_NB(T)                                                                 \
  ffi::Ffi::Bind()                                                                    \
      .Arg<ffi::Buffer<T>>()                                                          \
      .Arg<ffi::Buffer<T>>()                                                          \
      .Attr<int64_t>("ncx")                                                           \
      .Attr<int64_t>("ncy")                                                           \
      .Attr<int64_t>("ncz")                                                           \
      .Ret<ffi::Buffer<ffi::S32>>()                                                   \
      .Ret<ffi::Buffer<ffi::S32>>()

XLA_FFI_DEFINE_HANDLER_SYMBOL(FjCellNeighborsF32, CellNeighbors<ffi::F32>, FJ_BIND_NB(ffi::F32));
XLA_FFI_DEFINE_HANDLER_SYMBOL(FjCellNeighborsF64, CellNeighbors<ffi::F64>, FJ_BIND_NB(ffi::F64));

// max_i |minimum-image(pos_i - ref_i)|^2 (the Verlet-skin check of make_runner, every
// step): one pass instead of XLA-CPU's separate wrap and reduction loops. params: Lx,
// Ly, Lz (<= 0: not periodic).
template <ffi::DataType T>
static ffi::Error MaxDisp2(ffi::Buffer<T> pos, ffi::Buffer<T> ref, ffi::Buffer<T> params,
                           ffi::ResultBuffer<T> out) {
  using F = ffi::NativeType<T>;
  const int64_t n = pos.dimensions()[0];
  if (pos.element_count() != 3 * n || ref.element_count() != 3 * n || params.element_count() < 3)
    return ffi::Error::InvalidArgument("max_disp2: positions must be (N, 3), the same shape as the reference");
  const F* P = pos.typed_data();
  const F* Q = ref.typed_data();
  const F* L = params.typed_data();
  const F iL[3] = {L[0] > F(0) ? F(1) / L[0] : F(0), L[1] > F(0) ? F(1) / L[1] : F(0),
                   L[2] > F(0) ? F(1) / L[2] : F(0)};
  F m = 0;
  for (int64_t i = 0; i < n; ++i) {
    F d2 = 0;
    for (int c = 0; c < 3; ++c) {
      F d = P[3 * i + c] - Q[3 * i + c];
      d -= L[c] * std::floor(d * iL[c] + F(0.5));  // iL = 0: not periodic, d unchanged
      d2 += d * d;
    }
    m = d2 > m ? d2 : m;
  }
  *out->typed_data() = m;
  return ffi::Error::Success();
}

#define FJ_BIND_MD(T) \
  ffi::Ffi::Bind().Arg<ffi::Buffer<T>>().Arg<ffi::Buffer<T>>().Arg<ffi::Buffer<T>>().Ret<ffi::Buffer<T>>()

XLA_FFI_DEFINE_HANDLER_SYMBOL(FjMaxDisp2F32, MaxDisp2<ffi::F32>, FJ_BIND_MD(ffi::F32));
XLA_FFI_DEFINE_HANDLER_SYMBOL(FjMaxDisp2F64, MaxDisp2<ffi::F64>, FJ_BIND_MD(ffi::F64));
