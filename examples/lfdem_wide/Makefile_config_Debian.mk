#=======================================#
#  Debian 12 (bookworm): libsuitesparse-dev (CHOLMOD 3.0.14),
#  reference BLAS/LAPACK (libblas3, liblapack3), g++ 12, single-threaded
#=======================================#
DSFMT_RNG = no
UseMetis = no
install_dir = ~/bin/
CXX = g++
override_default_cholmod = true
Cholmod_path = -I /usr/include/suitesparse
Cholmod_Linking_Flags = -lcholmod
# not built in a git checkout: pin the version string to the mirrored commit
CXXFLAGS_EXTRA = -DGIT_VERSION=\"00fa7cc0\"
Blas_Linking_Flags = -lblas
Lapack_Linking_Flags = -llapack
Extra_Linking_Flags =
