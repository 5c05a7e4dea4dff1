# gnuplot -e "dir='bench/out'" bench/scaling_plot.gp  ->  bench/out/scaling.png
if (!exists("dir")) dir = 'bench/out'
set terminal pngcairo size 1200,480 font "sans,10"
set output dir.'/scaling.png'
set multiplot layout 1,2
set logscale xy
set grid
set key top left
set title 'Cost against states (chain of masses, 10 s, 1 ms grid)'
set xlabel 'states'
set ylabel 'time per call [s]'
plot dir.'/scaling_states.dat' using 2:3 with linespoints title 'exact engine, every state and row', \
     ''                        using 2:7 with linespoints title 'exact engine, one row (selective)', \
     ''                        using 2:4 with linespoints title 'CVODE (rtol 1e-10)', \
     ''                        using 2:5 with linespoints title 'LQR (ContinuousLqr)'
set title 'Cost against horizon (paper loop with Wk, 13 states)'
set xlabel 'horizon [s]'
plot dir.'/scaling_horizon.dat' using 1:3 with linespoints title 'exact engine, every row', \
     ''                         using 1:6 with linespoints title 'exact engine, one row (selective)', \
     ''                         using 1:4 with linespoints title 'CVODE (rtol 1e-10)'
unset multiplot
