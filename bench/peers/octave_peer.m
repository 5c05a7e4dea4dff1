% GNU Octave peer of gaintune's micro-benchmarks (issue 6): octave + octave-control (Debian).
%   octave --no-gui --quiet bench/peers/octave_peer.m [repetitions]
% Prints one JSON object of medians in seconds. The plant, the road step with its state jump and
% the tuning OBJECTIVE are exactly those written in the header of scipy_peer.py (read it there):
% J = settling time (2 % of peak |y|, interpolated) + 0.1 * rebound percent of y on the 0.25 m
% road step, 10 s, 1 ms grid, in log-gain coordinates K = exp(p), p0 = log(K_paper); J = 1000 when
% unstable, not finite or not settled.
% Kernels: simulate_exact_road_step and simulate_exact_output (precomputed propagators with
% doubling, as in SciPy; the objective uses them), simulate_exact_road_step_modal and
% simulate_exact_output_modal (the modal form of the runs before issue 16), simulate_exact_lsim
% (lsim from the jumped initial state), simulate_ode_road_step (lsode, BDF, rtol 1e-10,
% atol 1e-14 * 0.25, analytic Jacobian), lqr, place, tune_nelder_mead_2000 (fminsearch,
% MaxFunEvals 2000, TolX = TolFun = 0; its initial simplex is Octave's own, not SciPy's).
1;
pkg load control

function [Z, lam] = simulate_modal(K, P)
  Acl = P.AZ - P.BZ * K(:)';
  [V, L] = eig(Acl);
  lam = diag(L);
  zss = -Acl \ (P.EZ * P.step);
  c = V \ (P.Z0 - zss);
  Z = real((V .* c.') * exp(lam * P.T)) + zss;
end

function y = simulate_modal_y(K, P)
  % y alone (row 3 of z): what an objective on y needs.
  Acl = P.AZ - P.BZ * K(:)';
  [V, L] = eig(Acl);
  lam = diag(L);
  zss = -Acl \ (P.EZ * P.step);
  c = V \ (P.Z0 - zss);
  y = real((V(3, :) .* c.') * exp(lam * P.T)) + zss(3);
end

function Z = simulate_doubling(K, P)
  % The state on the grid by precomputed propagators (as scipy_peer.py's): Phi = expm(Acl dt),
  % d_k = z_k - zss, D(:, m+1:2m) = Phi^m D(:, 1:m), 14 matrix products.
  Acl = P.AZ - P.BZ * K(:)';
  Phi = expm(Acl * 1e-3);
  zss = -Acl \ (P.EZ * P.step);
  nt = numel(P.T);
  D = zeros(5, nt);
  D(:, 1) = P.Z0 - zss;
  m = 1; Pm = Phi;
  while (m < nt)
    n = min(m, nt - m);
    D(:, m+1:m+n) = Pm * D(:, 1:n);
    m += n;
    if (m < nt) Pm = Pm * Pm; end
  end
  Z = D + zss;
end

function Z = simulate_lsim(K, P)
  Acl = P.AZ - P.BZ * K(:)';
  sys = ss(Acl, P.EZ, eye(5), zeros(5, 1));
  [~, ~, X] = lsim(sys, P.step * ones(numel(P.T), 1), P.T(:), P.Z0);
  Z = X.';
end

function Z = simulate_ode(K, P)
  Acl = P.AZ - P.BZ * K(:)';
  b = P.EZ * P.step;
  lsode_options("relative tolerance", 1e-10);
  lsode_options("absolute tolerance", 1e-14 * P.step);
  lsode_options("integration method", "stiff");
  f = @(z, t) Acl * z + b;
  jac = @(z, t) Acl;
  Z = lsode({f, jac}, P.Z0, P.T(:)).';
end

function J = objective_from_y(e, P)
  ae = abs(e);
  [peak, ip] = max(ae);
  if (!all(isfinite(e)) || peak == 0) J = P.penalty; return; end
  band = P.band * peak;
  if (ae(end) > band) J = P.penalty; return; end
  outside = find(ae > band);
  if (isempty(outside))
    ts = P.T(1);
  else
    k = outside(end) + 1;
    a = e(k - 1); b = e(k);
    if (a > 0) lev = band; else lev = -band; end
    frac = min(max((a - lev) / (a - b), 0), 1);
    ts = P.T(k - 1) + frac * (P.T(k) - P.T(k - 1));
  end
  ep = e(ip);
  rebound = 100 * max(0, max(-sign(ep) * e)) / abs(ep);
  J = ts + 0.1 * rebound;
end

function J = objective(p, P)
  K = exp(p);
  if (max(real(eig(P.AZ - P.BZ * K(:)'))) >= 0) J = P.penalty; return; end
  Z = simulate_doubling(K, P);
  J = objective_from_y(Z(3, :), P);
end

function K = lqr_kernel(P)
  K = lqr(P.AZ, P.BZ, diag([1e4, 1e2, 1e4, 1, 1e5]), 1e-6);
end

function K = place_kernel(P)
  K = place(P.AZ, P.BZ, [-3+3i, -3-3i, -6, -10, -40]);
end

function m = median_time(fn, reps, min_time)
  fn();
  n = 1;
  while (true)
    t0 = tic; for i = 1:n, fn(); end; s = toc(t0);
    if (s >= min_time) break; end
    n *= 2;
  end
  per = zeros(reps, 1);
  for r = 1:reps
    t0 = tic; for i = 1:n, fn(); end; per(r) = toc(t0) / n;
  end
  m = median(per);
end

args = argv();
reps = 7;
if (numel(args) >= 1) reps = str2double(args{1}); end

M1 = 700; M2 = 90; K1 = 62000; K2 = 570000; B1 = 500; B2 = 22500;
A = [0 1 0 0;
     0 0 -K1/M1 -B1/M1;
     0 0 0 1;
     K2/M2 B2/M2 (-K1/M1 - (K1 + K2)/M2) (-B1/M1 - (B1 + B2)/M2)];
B = [0; 1/M1; 0; 1/M1 + 1/M2];
E = [0; 0; 0; -K2/M2];
E1 = [0; 0; 0; -B2/M2];
P.step = 0.25;
P.T = (0:10000) * 1e-3;
P.AZ = [A zeros(4, 1); 0 0 1 0 0];
P.BZ = [B; 0];
P.EZ = [E; 0];
P.Z0 = [E1 * P.step; 0];
P.band = 0.02;
P.penalty = 1000;
Kp = [250 500 300 200 150];

Zm = simulate_modal(Kp, P);
Zl = simulate_lsim(Kp, P);
chk_lsim = max(abs(Zm(3, :) - Zl(3, :)));
chk_obj = objective(log(Kp), P);
chk_dbl = max(max(abs(simulate_doubling(Kp, P) - Zm)));

r.tool = "octave";
r.version = OCTAVE_VERSION;
pk = pkg("list", "control");
r.control = pk{1}.version;
r.simulate_exact_road_step = median_time(@() simulate_doubling(Kp, P), reps, 0.05);
r.simulate_exact_output = median_time(@() simulate_doubling(Kp, P)(3, :), reps, 0.05);
r.simulate_exact_road_step_modal = median_time(@() simulate_modal(Kp, P), reps, 0.05);
r.simulate_exact_output_modal = median_time(@() simulate_modal_y(Kp, P), reps, 0.05);
r.simulate_exact_lsim = median_time(@() simulate_lsim(Kp, P), reps, 0.05);
r.lqr = median_time(@() lqr_kernel(P), reps, 0.05);
r.place = median_time(@() place_kernel(P), reps, 0.05);
r.objective_evaluation = median_time(@() objective(log(Kp), P), reps, 0.05);
r.simulate_ode_road_step = median_time(@() simulate_ode(Kp, P), 3, 0);
tt = zeros(3, 1);
opts = optimset("MaxFunEvals", 2000, "MaxIter", 2000, "TolX", 0, "TolFun", 0, "Display", "off");
for i = 1:3
  t0 = tic;
  [pbest, fbest, ~, out] = fminsearch(@(p) objective(p, P), log(Kp), opts);
  tt(i) = toc(t0);
end
r.tune_nelder_mead_2000 = median(tt);
r.tune_nelder_mead_2000_best = fbest;
r.tune_nelder_mead_2000_nfev = out.funcCount;
r.tune_nelder_mead_2000_K = exp(pbest);
r.checks.modal_vs_lsim_max_abs_y = chk_lsim;
r.checks.objective_paper_K = chk_obj;
r.checks.doubling_vs_modal_max_abs = chk_dbl;
r.checks.lqr_K = lqr_kernel(P);
r.checks.place_K = place_kernel(P);
printf("%s\n", jsonencode(r));
