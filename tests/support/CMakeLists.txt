#Shared test helpers(allocation counting).Not built under ASan / TSan replacement conflicts:
#the sanitizers' own operator new is replaced too, which they support.
deltamap_library(deltamap_test_support SOURCES allocation_counter.cpp)
